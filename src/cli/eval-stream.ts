/**
 * The shipped TypeScript pipeline as an evaluation back end (export/evaluate.py --pipeline ts).
 *
 *   tsx src/cli/eval-stream.ts --model public/models/<id>.json --obs obs.f32 --windows W
 *     [--samples 50] [--steps S] [--grid G] [--sampler ddim|dpmpp] [--seed 0] [--x0-clip on|off]
 *     [--batch-windows 64] [--threads 2] [--backend node|wasm] [--noise noise.f32] [--rigid off|end|x0|both]
 *
 * obs.f32: W observations of world positions [H][J][3] (float32, root first), the raw window
 * as the CLI reads it. Each window goes the CLI's way: toModelSpace, predict (the TS sampler
 * and its seeded noise streams, the per-window conditioning draw, batching), fromModelSpace
 * with the root held where the observation ends. Batches of `--batch-windows` windows share
 * one predict() call, seeded `seed + batch index` (the CLI's call seeds one stream the same way).
 * --noise replaces the seeded streams by given normals (float32): per batch, x_T [B][L][C] and then
 * each step's completion noise [B][L][C], B = windows x K, in the order the sampler asks for them
 * (export/evaluate.py writes the Python sampler's own noise there, for a common-noise comparison).
 *
 * stdout, per batch: one JSON line {"start", "windows"} and then the float32 world samples
 * [windows][K][N][J][3] (little-endian). stderr: one line naming the problem on error.
 */
import { readFileSync } from 'node:fs';
import { basename, dirname, join } from 'node:path';
import { parseManifest } from '../manifest';
import { oneLine } from '../message';
import { createNoiseModel, type OrtRuntime } from '../ort';
import { modelContext, predict, rigidModeOf } from '../predict';
import { RIGID_MODES, type RigidMode, isRigidMode } from '../rigid';
import { observedWindows, worldSamples } from '../windows';
import { SAMPLERS, type SamplerKind } from '../sampler';
import { isGrid } from '../grid';

function args(argv: string[]): Record<string, string> {
  const out: Record<string, string> = {};
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith('--') || argv[i + 1] === undefined) throw new Error(`bad argument "${argv[i]}"`);
    out[argv[i].slice(2)] = argv[i + 1];
  }
  return out;
}

function int(v: string | undefined, name: string, def: number, min = 1): number {
  if (v === undefined) return def;
  if (!/^\d{1,9}$/.test(v) || Number(v) < min) throw new Error(`--${name} must be a decimal integer of at least ${min}, got "${v}"`);
  return Number(v);
}

async function write(chunk: Uint8Array | string): Promise<void> {
  if (!process.stdout.write(chunk)) await new Promise((r) => process.stdout.once('drain', r));
}

async function main(): Promise<void> {
  const a = args(process.argv.slice(2));
  if (!a.model || !a.obs || !a.windows) throw new Error('give --model, --obs and --windows');
  const manifest = parseManifest(JSON.parse(readFileSync(a.model, 'utf8')), basename(a.model));
  const ctx = modelContext(manifest);
  const { H, N, J } = ctx;
  const W = int(a.windows, 'windows', 0, 0);
  const K = int(a.samples, 'samples', 50);
  const steps = int(a.steps, 'steps', manifest.default_steps);
  const grid = a.grid ?? manifest.default_grid ?? 'uniform';
  if (!isGrid(grid)) throw new Error(`unknown grid "${grid}"`);
  const sampler = (a.sampler ?? manifest.default_sampler) as SamplerKind;
  if (!SAMPLERS.includes(sampler)) throw new Error(`unknown sampler "${sampler}"`);
  const seed = int(a.seed, 'seed', 0, 0);
  const x0Clip = (a['x0-clip'] ?? 'on') === 'on' && ctx.clipRadius !== null;
  const bw = int(a['batch-windows'], 'batch-windows', 64);
  if (a.rigid !== undefined && !isRigidMode(a.rigid)) throw new Error(`--rigid must be one of ${RIGID_MODES.join(', ')}, got "${a.rigid}"`);
  const rigid = rigidModeOf(ctx, { rigid: a.rigid as RigidMode | undefined });
  const raw = readFileSync(a.obs);
  const obs = new Float32Array(raw.buffer, raw.byteOffset, raw.byteLength / 4);
  const S = H * J * 3;
  if (obs.length !== W * S) throw new Error(`${a.obs} has ${obs.length} values; ${W} windows of [${H}][${J}][3] need ${W * S}`);
  const backend = a.backend ?? 'node';
  const ort = (backend === 'wasm' ? await import('onnxruntime-web') : await import('onnxruntime-node')) as unknown as OrtRuntime;
  const bytes = new Uint8Array(readFileSync(join(dirname(a.model), manifest.onnx)));
  const threads = int(a.threads, 'threads', 2);
  const model = await createNoiseModel(ort, bytes, manifest, backend === 'wasm'
    ? { backend: 'wasm', executionProviders: ['wasm'], threads: 1, reason: 'onnxruntime-web in Node' }
    : { backend: 'cpu', executionProviders: ['cpu'], threads, reason: 'onnxruntime-node' });
  const NS = N * J * 3;
  let noise: Float32Array | null = null;
  if (a.noise) {
    const nb = readFileSync(a.noise);
    noise = new Float32Array(nb.buffer, nb.byteOffset, nb.byteLength / 4);
  }
  let at = 0;
  const take = (n: number): Float32Array => {
    if (!noise || at + n > noise.length) throw new Error(`${a.noise} holds ${noise?.length ?? 0} normals; the sampler needs more`);
    const out = noise.subarray(at, at + n);
    at += n;
    return out;
  };
  for (let s = 0, b = 0; s < W; s += bw, b++) {
    const n = Math.min(bw, W - s);
    // each observation is a clip of H frames, its window starting at frame 0
    const clips = Array.from({ length: n }, (_, w) => obs.subarray((s + w) * S, (s + w + 1) * S));
    const windows = clips.flatMap((c) => observedWindows(ctx, c, [0]));
    const res = await predict(model, ctx, {
      windows, mode: 'predict', samples: K, steps, sampler, grid, seed: seed + b, x0Clip, rigid,
      ...(noise ? { noise: { initial: (m: number) => take(m), step: (_i: number, m: number) => take(m) } } : {}),
    });
    const out = new Float32Array(n * K * NS);
    clips.forEach((c, w) => out.set(worldSamples(ctx, res.motion, c, 0, w, K), w * K * NS));
    await write(JSON.stringify({ start: s, windows: n }) + '\n');
    await write(new Uint8Array(out.buffer));
  }
  if (noise && at !== noise.length) throw new Error(`${a.noise} holds ${noise.length} normals; the sampler used ${at}`);
  await model.release();
}

main().catch((e: unknown) => {
  console.error(`error: ${oneLine(e instanceof Error ? e.message : String(e))}`);
  process.exit(1);
});
