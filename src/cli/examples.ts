/**
 * The app's built-in examples, made from real motion capture: the CMU clips of the shared data
 * (../shared/data/cmu-bvh, or $HUMANMAC_DATA/cmu-bvh) through the project's own BVH importer
 * (the CLI's: up axis, units, T-pose frame dropped, retargeted to the model's skeleton and fps,
 * feet on the floor), written as the CLI's motion JSON:
 *
 *   npm run examples [-- --data <dir>] [--models h36m-web,humaneva-web] [--samples 10]
 *
 * Each example is the clip from its first motion frame: the model's observation window and then
 * the real continuation, as far as the clip goes (CMU clips here are 1.1-2.0 s; H36M predicts 2 s
 * after 0.5 s, so its examples carry 0.6-1.5 s of ground truth). Each is scored as the app shows it
 * (the model's default download and settings, K samples, seed 0): best-of-K ADE over the real
 * continuation, beside zero-velocity (the last observed pose held). public/examples/<model>/index.json
 * lists them in CMU_CLIPS order, with their labels, scores and the CMU acknowledgement.
 */
import { existsSync, mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { basename, dirname, join, resolve } from 'node:path';
import { parseManifest, type Manifest } from '../manifest';
import { createNoiseModel, type OrtRuntime } from '../ort';
import { toModelSpace } from '../pose';
import { modelContext, predict } from '../predict';
import { observedWindows } from '../windows';
import { importBvhClip } from './bvh-io';

const ROOT = resolve(dirname(new URL(import.meta.url).pathname), '..', '..');

/**
 * The CMU clips and what they show (the CMU index's descriptions, in words a visitor reads), in the
 * order the app lists them. The first is the one the app opens with: a clip both models predict
 * better than zero-velocity (see the scores in index.json) with 1.4 s of real continuation at 50 fps.
 */
export const CMU_CLIPS: readonly { file: string; label: string }[] = [
  { file: '102_31.bvh', label: 'Basketball: drive left, then right' },
  { file: '09_03.bvh', label: 'Run' },
  { file: '16_53.bvh', label: 'Run, then turn right' },
  { file: '75_02.bvh', label: 'Run and jump' },
  { file: '102_03.bvh', label: 'Basketball: tight move to the left' },
  { file: '102_15.bvh', label: 'Basketball: spin to the right' },
  { file: '102_16.bvh', label: 'Basketball: evasive walk to the left' },
  { file: '127_30.bvh', label: 'Run and duck under an obstacle' },
];

export const CMU_ACKNOWLEDGEMENT = 'The data used in this project was obtained from mocap.cs.cmu.edu. The database was created with funding from NSF EIA-0196217.';

export interface ExampleScore {
  /** Best-of-K ADE over the real continuation (metres, the paper's L2 over the root-relative pose vector). */
  ade: number;
  /** The same for the last observed pose held still. */
  zeroVelocity: number;
  /** Frames of real continuation scored. */
  frames: number;
}

/** Best-of-K ADE of samples [K][N][C] against the continuation of `clip` after the observation, over the frames the clip has. */
export function scoreExample(motion: Float64Array, K: number, clipModel: Float64Array, frames: number, H: number, N: number, C: number): ExampleScore {
  const G = Math.min(frames - H, N - H);
  const dist = (a: ArrayLike<number>, ao: number, b: ArrayLike<number>, bo: number) => {
    let s = 0;
    for (let c = 0; c < C; c++) s += (a[ao + c] - b[bo + c]) ** 2;
    return Math.sqrt(s);
  };
  let best = Infinity, zero = 0;
  for (let k = 0; k < K; k++) {
    let sum = 0;
    for (let f = 0; f < G; f++) sum += dist(motion, (k * N + H + f) * C, clipModel, (H + f) * C);
    best = Math.min(best, sum / G);
  }
  for (let f = 0; f < G; f++) zero += dist(clipModel, (H - 1) * C, clipModel, (H + f) * C);
  return { ade: best, zeroVelocity: zero / G, frames: G };
}

async function main(): Promise<void> {
  const argv = process.argv.slice(2);
  const opt = (name: string, def: string) => {
    const i = argv.indexOf(`--${name}`);
    if (i >= 0 && argv[i + 1] === undefined) throw new Error(`--${name} needs a value`);
    return i >= 0 ? argv[i + 1] : def;
  };
  for (let i = 0; i < argv.length; i += 2) if (!['--data', '--models', '--samples'].includes(argv[i])) throw new Error(`unknown option ${argv[i]}; valid: --data --models --samples`);
  const data = resolve(opt('data', process.env.HUMANMAC_DATA ?? join(ROOT, '..', 'shared', 'data')));
  const cmu = join(data, 'cmu-bvh');
  const K = Number(opt('samples', '10'));
  if (!Number.isInteger(K) || K < 1 || K > 50) throw new Error('--samples must be 1..50');
  const ort = (await import('onnxruntime-node')) as unknown as OrtRuntime;
  for (const id of opt('models', 'h36m-web,humaneva-web').split(',')) {
    // scored with what the app loads by default: the fp16 file where there is one
    const candidates = [`${id}.fp16.json`, `${id}.json`].map((f) => join(ROOT, 'public', 'models', f));
    const manPath = candidates.find((p) => existsSync(p));
    if (!manPath) throw new Error(`no manifest for ${id} in public/models`);
    const manifest: Manifest = parseManifest(JSON.parse(readFileSync(manPath, 'utf8')), basename(manPath));
    const ctx = modelContext(manifest);
    const { H, N, J, C } = ctx;
    const model = await createNoiseModel(ort, new Uint8Array(readFileSync(join(dirname(manPath), manifest.onnx))), manifest,
      { backend: 'cpu', executionProviders: ['cpu'], threads: 2, reason: 'onnxruntime-node' });
    const rows: { file: string; label: string; source: string; frames: number; ground_truth_s: number; ade_best_of_k: number; ade_zero_velocity: number }[] = [];
    const outDir = join(ROOT, 'public', 'examples', id);
    rmSync(outDir, { recursive: true, force: true });
    mkdirSync(outDir, { recursive: true });
    for (const c of CMU_CLIPS) {
      const clip = importBvhClip(readFileSync(join(cmu, c.file), 'utf8'), manifest, c.file);
      if (clip.frames < H + 1) throw new Error(`${c.file}: ${clip.frames} frames at ${manifest.fps} fps, fewer than the observation and one more`);
      const frames = Math.min(clip.frames, N);
      const res = await predict(model, ctx, { windows: observedWindows(ctx, clip.data, [0]), mode: 'predict', samples: K, steps: manifest.default_steps, grid: manifest.default_grid ?? 'uniform', sampler: manifest.default_sampler, seed: 0 });
      const sc = scoreExample(res.motion, K, toModelSpace(clip.data, frames, J), frames, H, N, C);
      const stem = c.file.replace(/\.bvh$/, '');
      const file = `cmu-${stem}.json`;
      const pos: number[][][] = Array.from({ length: frames }, (_, f) => Array.from({ length: J }, (_, j) =>
        [0, 1, 2].map((d) => Number(clip.data[(f * J + j) * 3 + d].toFixed(4)))));
      writeFileSync(join(outDir, file), JSON.stringify({ fps: manifest.fps, joints: manifest.joints, frames: pos }) + '\n');
      rows.push({ file, label: `${c.label} (CMU ${stem})`, source: `CMU ${stem}`, frames, ground_truth_s: +((frames - H) / manifest.fps).toFixed(2),
        ade_best_of_k: +sc.ade.toFixed(4), ade_zero_velocity: +sc.zeroVelocity.toFixed(4) });
      process.stderr.write(`${id} ${c.file}: ${frames} frames, ADE best of ${K} ${sc.ade.toFixed(4)} vs zero-velocity ${sc.zeroVelocity.toFixed(4)}\n`);
    }
    await model.release();
    writeFileSync(join(outDir, 'index.json'), JSON.stringify({
      model: id, scored_with: manifest.id, sha256: manifest.sha256,
      how: `CMU motion capture through the project's BVH importer (npm run examples); scored with ${manifest.id} at its defaults, ${K} samples, seed 0`,
      acknowledgement: CMU_ACKNOWLEDGEMENT, samples: K, examples: rows,
    }, null, 1) + '\n');
    process.stderr.write(`wrote ${outDir} (${rows.length} examples)\n`);
  }
}

if (process.argv[1] && resolve(process.argv[1]) === resolve(new URL(import.meta.url).pathname)) {
  main().catch((e) => {
    process.stderr.write(`error: ${e instanceof Error ? e.message : String(e)}\n`);
    process.exit(1);
  });
}
