/**
 * humanmac CLI:
 *   npm run cli -- predict --input <file.bvh|file.json> --out <out.json|out.bvh>
 *     [--model public/models/<id>.json] [--samples 10] [--steps S] [--sampler ddim|dpmpp]
 *     [--grid uniform|linear|quadratic|signal] [--seed 0]
 *     [--start F[,F2,...]] [--mode predict|switch|control] [--target <file.json|file.bvh>]
 *     [--parts left_arm,right_leg,...] [--backend node|wasm] [--x0-clip on|off] [--rigid end|x0|both|off]
 * --start: first frame of each observation window, counted at the model's fps.
 * --grid: the time grid of the steps (default: the manifest's default_grid, else uniform);
 *   uniform takes a divisor of noise_steps, linear, quadratic and signal any count up to 990 (of 1000).
 * --x0-clip: the manifest's pose-space x0 clipping (on, its default when the manifest has x0_clip) or
 *   none (off: the reference sampler).
 * --rigid: where the bones are held at the observed skeleton's lengths: on the final samples (end),
 *   on every step's x0 estimate (x0), both, or not at all (off: the paper's protocol); default: the
 *   manifest's rigid, else off.
 * Flags are strict: integers are plain decimal digits (no sign, hex, exponent or
 * spaces), lists have no empty entries.
 * BVH input: the up axis, units and absolute/relative root channels are detected
 * from the file, a T-pose first frame is dropped (so --start 0 is the first frame
 * of motion), and the lowest foot is put on the floor (z = 0).
 * Errors: exit code 1 and one line naming the problem and the file, control
 * characters escaped, at most ~300 characters.
 */
import { existsSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { basename, dirname, extname, join, resolve } from 'node:path';
import { parseManifest, type Manifest } from '../manifest';
import { createNoiseModel, type OrtRuntime } from '../ort';
import { toModelSpace } from '../pose';
import { observedWindows, worldSamples } from '../windows';
import { modelContext, predict, rigidModeOf, type WindowSpec } from '../predict';
import { RIGID_MODES, type RigidMode, isRigidMode } from '../rigid';
import { MODES, type Mode } from '../completion';
import { checkBoneLengths, parseMotionJson, resampleClip, type PositionsClip } from '../motion-json';
import { oneLine, quote } from '../message';
import { predictionJson } from '../prediction-json';
import { SAMPLERS, type SamplerKind } from '../sampler';
import { GRIDS } from '../schedule';
import { gridStepsError, gridSuffix, isGrid, maxGridSteps } from '../grid';
import { importBvhClip, exportBvh } from './bvh-io';

export class CliError extends Error {
  constructor(message: string, max?: number) {
    super(oneLine(message, max));
    this.name = 'CliError';
  }
}

const USAGE = 'usage: npm run cli -- predict --input <file.bvh|file.json> --out <out.json|out.bvh> [--model <manifest.json>] [--samples 10] [--steps S] [--sampler ddim|dpmpp] [--grid uniform|linear|quadratic|signal] [--seed 0] [--start F[,F2,...]] [--mode predict|switch|control] [--target <file>] [--parts a,b] [--backend node|wasm] [--x0-clip on|off]';

const FLAGS = ['input', 'out', 'model', 'samples', 'steps', 'sampler', 'grid', 'seed', 'start', 'mode', 'target', 'parts', 'backend', 'x0-clip', 'rigid'];
/** The usage line for error messages (the full USAGE goes out only when no command is given). */
const SHORT_USAGE = 'usage: npm run cli -- predict --input <file.bvh|file.json> --out <out.json|out.bvh> [options] (run without arguments for the options)';

export function parseArgs(argv: string[]): Record<string, string> {
  const [cmd, ...rest] = argv;
  if (cmd !== 'predict') throw cmd ? new CliError(`unknown command ${quote(cmd)}; ${SHORT_USAGE}`) : new CliError(USAGE, 1000);
  const out: Record<string, string> = {};
  for (let i = 0; i < rest.length; i++) {
    const a = rest[i];
    if (!a.startsWith('--')) throw new CliError(`unexpected argument ${quote(a)}; ${SHORT_USAGE}`);
    const key = a.slice(2);
    if (!FLAGS.includes(key)) throw new CliError(`unknown option --${quote(key).slice(1, -1)}; valid: ${FLAGS.map((f) => `--${f}`).join(' ')}`);
    if (key in out) throw new CliError(`option --${key} given twice`);
    const v = rest[++i];
    if (v === undefined || v.startsWith('--')) throw new CliError(`option --${key} needs a value`);
    out[key] = v;
  }
  for (const req of ['input', 'out']) if (!out[req]) throw new CliError(`missing --${req}; ${SHORT_USAGE}`);
  return out;
}

/** A flag's integer: decimal digits only (no sign, hex, exponent, spaces), within [min, max]. */
export function intArg(v: string | undefined, name: string, def: number, min: number, max: number): number {
  if (v === undefined) return def;
  const n = /^[0-9]{1,12}$/.test(v) ? Number(v) : NaN;
  if (!Number.isInteger(n) || n < min || n > max) throw new CliError(`--${name} must be a decimal integer in [${min}, ${max}], got ${quote(v)}`);
  return n;
}

/** A comma-separated flag value: no empty entries. */
export function listArg(v: string, name: string): string[] {
  const items = v.split(',');
  const empty = items.findIndex((s) => !s.trim());
  if (empty >= 0) throw new CliError(`--${name}: entry ${empty + 1} of ${quote(v)} is empty`);
  return items.map((s) => s.trim());
}

const MAX_INPUT_BYTES = 50_000_000;

function readText(path: string, what: string): string {
  if (!existsSync(path)) throw new CliError(`${what} not found: ${path}`);
  const st = statSync(path);
  if (!st.isFile()) throw new CliError(`${what} ${path} is not a file`);
  if (st.size > MAX_INPUT_BYTES) throw new CliError(`${what} ${basename(path)} is ${(st.size / 1e6).toFixed(1)} MB, more than the limit of ${MAX_INPUT_BYTES / 1e6} MB`);
  return readFileSync(path, 'utf8');
}

export function defaultManifestPath(root: string): string {
  const idx = join(root, 'public', 'models', 'index.json');
  if (existsSync(idx)) {
    const list = JSON.parse(readFileSync(idx, 'utf8')) as { models?: { manifest: string; default?: boolean }[] };
    const d = list.models?.find((m) => m.default) ?? list.models?.[0];
    if (d) return join(root, 'public', 'models', basename(d.manifest));
  }
  return join(root, 'public', 'models', 'h36m-web.fp16.json');
}

function loadClip(path: string, manifest: Manifest, what: string): PositionsClip {
  const ext = extname(path).toLowerCase();
  const text = readText(path, what);
  if (ext === '.json') {
    const c = parseMotionJson(text, manifest.joints, basename(path));
    if (manifest.bone_lengths) checkBoneLengths(c, manifest.parents, manifest.bone_lengths, basename(path));
    try {
      return resampleClip(c, manifest.fps);
    } catch (e) {
      throw new CliError(`${basename(path)}: ${(e as Error).message}`);
    }
  }
  if (ext === '.bvh') return importBvhClip(text, manifest, basename(path));
  throw new CliError(`${what} must be a .bvh or .json file: ${path}`);
}

async function loadRuntime(kind: string): Promise<OrtRuntime> {
  if (kind === 'node') return (await import('onnxruntime-node')) as unknown as OrtRuntime;
  if (kind === 'wasm') return (await import('onnxruntime-web')) as unknown as OrtRuntime;
  throw new CliError(`--backend must be node or wasm, got "${kind}"`);
}

export async function run(argv: string[], log: (s: string) => void = console.log): Promise<void> {
  const a = parseArgs(argv);
  const root = resolve(dirname(new URL(import.meta.url).pathname), '..', '..');
  const manPath = a.model ?? defaultManifestPath(root);
  let manifest: Manifest;
  try {
    manifest = parseManifest(JSON.parse(readText(manPath, 'model manifest')), basename(manPath));
  } catch (e) {
    throw new CliError(e instanceof SyntaxError ? `model manifest ${manPath} is not valid JSON (${e.message})` : (e as Error).message);
  }
  const ctx = modelContext(manifest);
  const { H, N, J } = ctx;
  const K = intArg(a.samples, 'samples', 10, 1, 1000);
  const grid = a.grid ?? manifest.default_grid ?? 'uniform';
  if (!isGrid(grid)) throw new CliError(`--grid must be one of ${GRIDS.join(', ')}, got "${a.grid}"`);
  const T = manifest.noise_steps;
  const steps = intArg(a.steps, 'steps', manifest.default_steps, 1, T);
  if (gridStepsError(steps, T, grid)) {
    const def = a.steps === undefined ? ` (the model's default, for its ${manifest.default_grid ?? 'uniform'} grid): pass --steps` : '';
    throw new CliError(grid === 'uniform' ? `--steps must divide ${T}, got ${steps}${def}` : `--steps must be in 1..${maxGridSteps(T, grid)} for --grid ${grid}, got ${steps}${def}`);
  }
  const seed = intArg(a.seed, 'seed', 0, 0, 2 ** 31 - 1);
  const mode = (a.mode ?? 'predict') as Mode;
  if (!MODES.includes(mode)) throw new CliError(`--mode must be one of ${MODES.join(', ')}, got "${a.mode}"`);
  const sampler = (a.sampler ?? manifest.default_sampler) as SamplerKind;
  if (!SAMPLERS.includes(sampler)) throw new CliError(`--sampler must be one of ${SAMPLERS.join(', ')}`);
  const clipArg = a['x0-clip'];
  if (clipArg !== undefined && clipArg !== 'on' && clipArg !== 'off') throw new CliError(`--x0-clip must be on or off, got "${clipArg}"`);
  if (clipArg === 'on' && ctx.clipRadius === null) throw new CliError(`--x0-clip on: the model's manifest has no x0_clip (and bone_lengths)`);
  const x0Clip = clipArg !== 'off' && ctx.clipRadius !== null;
  if (a.rigid !== undefined && !isRigidMode(a.rigid)) throw new CliError(`--rigid must be one of ${RIGID_MODES.join(', ')}, got ${quote(a.rigid)}`);
  const rigid = rigidModeOf(ctx, { rigid: a.rigid as RigidMode | undefined });
  const parts = a.parts !== undefined ? listArg(a.parts, 'parts') : undefined;
  if (parts) for (const p of parts) if (!Object.hasOwn(manifest.groups, p)) throw new CliError(`unknown body part ${quote(p)}; valid: ${Object.keys(manifest.groups).join(', ')}`);
  if (mode === 'control' && !parts?.length) throw new CliError('--mode control needs --parts');
  const outExt = extname(a.out).toLowerCase();
  if (outExt !== '.json' && outExt !== '.bvh') throw new CliError(`--out must end in .json or .bvh: ${a.out}`);

  const clip = loadClip(a.input, manifest, 'input');
  const starts = a.start !== undefined ? listArg(a.start, 'start').map((s) => intArg(s, 'start', 0, 0, 1e9)) : [0];
  for (const s of starts) {
    if (s + H > clip.frames) throw new CliError(`input has ${clip.frames} frames at ${manifest.fps} fps; a window starting at ${s} needs ${s + H} (the observation is ${H} frames)`);
  }
  let target: Float64Array | undefined;
  let refClip: PositionsClip | undefined;
  if (mode === 'switch') {
    if (!a.target) throw new CliError('--mode switch needs --target <file.json|file.bvh>');
    const tc = loadClip(a.target, manifest, 'target');
    const M = manifest.switch_frames;
    const x = toModelSpace(tc.data, tc.frames, J);
    target = new Float64Array(M * ctx.C);
    for (let i = 0; i < M; i++) target.set(x.subarray(Math.min(i, tc.frames - 1) * ctx.C, (Math.min(i, tc.frames - 1) + 1) * ctx.C), i * ctx.C);
  } else if (mode === 'control') {
    refClip = a.target ? loadClip(a.target, manifest, 'target') : clip;
  }
  const windows: WindowSpec[] = starts.map((s) => {
    const w: WindowSpec = { ...observedWindows(ctx, clip.data, [s])[0], target };
    if (refClip) {
      const rs = a.target ? 0 : s;
      if (rs + N > refClip.frames) throw new CliError(`control needs a reference of ${N} frames from frame ${rs}; ${a.target ? 'the target' : 'the input'} has ${refClip.frames}`);
      w.reference = toModelSpace(refClip.data, N, J, rs);
    }
    return w;
  });
  const ort = await loadRuntime(a.backend ?? 'node');
  const bytes = new Uint8Array(readFileSync(join(dirname(manPath), manifest.onnx)));
  const choice = a.backend === 'wasm'
    ? { backend: 'wasm' as const, executionProviders: ['wasm'], threads: 1, reason: 'onnxruntime-web (WASM) in Node' }
    : { backend: 'cpu' as const, executionProviders: ['cpu'], threads: 2, reason: 'onnxruntime-node' };
  const model = await createNoiseModel(ort, bytes, manifest, choice);
  try {
    // one call of the network with the manifest's shapes: a wrong n_pre or channels fails here, named
    await model.eps(new Float32Array(manifest.n_pre * manifest.channels), Int32Array.of(1), new Float32Array(manifest.n_pre * manifest.channels), Float32Array.of(1), 1);
  } catch (e) {
    await model.release();
    const why = (e instanceof Error ? e.message : String(e)).split('\n')[0].slice(0, 120);
    throw new CliError(`model manifest ${basename(manPath)}: fields "n_pre" (${manifest.n_pre}) and "channels" (${manifest.channels}) do not fit ${manifest.onnx}: onnxruntime says ${why}`);
  }
  const res = await predict(model, ctx, { windows, mode, parts, samples: K, steps, sampler, grid, seed, x0Clip, rigid });
  await model.release();

  const S = J * 3;
  const out = predictionJson(manifest, { mode, sampler, steps, grid, x0Clip: x0Clip ? manifest.x0_clip! : null, rigid, seed, samplesPerWindow: K }, starts.map((s0, wi) => {
    const world = worldSamples(ctx, res.motion, clip.data, s0, wi, K);
    return {
      start: s0, observed: clip.data, observedOffset: s0 * S, samples: world, conditioned: res.condUsed[wi] === 1, conditionedSamples: res.condSamples,
      ...(s0 + N <= clip.frames ? { groundTruth: clip.data, groundTruthOffset: (s0 + H) * S } : {}),
    };
  }));
  if (outExt === '.json') {
    writeFileSync(a.out, JSON.stringify(out));
    log(`wrote ${a.out}: ${starts.length} window(s) x ${K} samples, ${steps} ${sampler} steps${gridSuffix(grid)}`);
  } else {
    const files: string[] = [];
    const stem = a.out.slice(0, -4);
    (out.windows as { samples: number[][][][] }[]).forEach((w, wi) => {
      w.samples.forEach((smp, k) => {
        const f = `${stem}${wi ? `.w${wi}` : ''}${k ? `.${k}` : ''}.bvh`;
        writeFileSync(f, exportBvh(smp, manifest));
        files.push(f);
      });
    });
    log(`wrote ${files.length} BVH file(s): ${files[0]}${files.length > 1 ? ` ... ${files[files.length - 1]}` : ''}`);
  }
}

const isMain = process.argv[1] && resolve(process.argv[1]) === resolve(new URL(import.meta.url).pathname);
if (isMain) {
  run(process.argv.slice(2)).catch((e: unknown) => {
    const msg = e instanceof Error ? e.message : String(e);
    console.error(`error: ${e instanceof CliError ? msg : oneLine(msg)}`);
    process.exit(1);
  });
}
