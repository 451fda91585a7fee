/**
 * Prediction for the UI and the CLI: windows in, K samples per window out, all
 * windows x samples through the network together at every step.
 */
import { type Dct, dctForward, dctInverse, makeDct } from './dct';
import { type RigidMode, observedLengths, projectRigidRows, rigidAtEnd, rigidOnX0 } from './rigid';
import { type ModelDims, modelDims } from './dims';
import { type Mode, completionInputs, padObservation, projectMask } from './completion';
import type { Manifest } from './manifest';
import { Rng } from './rng';
import { type NoiseModel, type NoiseSource, type Problem, type StepInfo, sample, seededNoise, stepFunction } from './sampler';
import { cosineAlphaBar, timeGrid } from './schedule';
import type { SamplingRequest } from './sampling';
import { clipRadius } from './x0clip';

export interface ModelContext extends ModelDims {
  manifest: Manifest;
  dct: Dct;
  alphaBar: Float64Array;
  /** The manifest's pose-space x0 clipping radius per non-root joint, or null when it has none. */
  clipRadius: Float64Array | null;
}

export function modelContext(manifest: Manifest): ModelContext {
  const d = modelDims(manifest);
  const clip = manifest.x0_clip !== undefined && manifest.bone_lengths ? clipRadius(manifest.parents, manifest.bone_lengths, manifest.x0_clip) : null;
  return { ...d, manifest, dct: makeDct(d.N, d.L), alphaBar: cosineAlphaBar(manifest.noise_steps, manifest.schedule.s), clipRadius: clip };
}

export interface WindowSpec {
  /** Observed frames, model space [H][C]. */
  observed: ArrayLike<number>;
  /** Switch: target frames [M][C] (model space) held at the end. */
  target?: ArrayLike<number>;
  /** Control: reference motion [N][C]. */
  reference?: ArrayLike<number>;
}

/** Windows and how to sample them (sampler, grid and parts may be left to their defaults). */
export interface PredictRequest extends SamplingRequest {
  windows: WindowSpec[];
  /** Override the manifest's mod_test (probability that conditioning is used, per window). */
  modTest?: number;
  /** Override the manifest's cond_per. */
  condPer?: 'window' | 'sample';
  noise?: NoiseSource;
  onStep?: (info: StepInfo) => void | Promise<void>;
  signal?: AbortSignal;
  trace?: boolean;
  maxBatch?: number;
  /** false: sample without the manifest's x0 clipping (as the reference does). Default: the manifest's. */
  x0Clip?: boolean;
  /** Bones at the observed lengths (rigid.ts): on each x0 estimate, at the end, both or off. Default: the manifest's rigid, else 'off'. */
  rigid?: RigidMode;
}

export interface PredictResult {
  /** [W][K][N][C] model-space motions (observed frames included). */
  motion: Float64Array;
  /** [W][K][L][C] final spectra: all that a sample is. */
  spectra: Float64Array;
  /** Per window: 1 if conditioning was used (cond_per 'sample': on some of its samples). */
  condUsed: number[];
  /** cond_per 'sample': per sample of a window (the same for every window), 1 if it was conditioned; else null. */
  condSamples: number[] | null;
  problems: Problem[];
  /** How the samples were made rigid ('end' / 'both': `motion` is projected, `spectra` are not). */
  rigid: RigidMode;
  /** Control: the held parts of `motion` are the reference from frame H on (holdParts; `spectra` hold them within the DCT's span). */
  heldExact: boolean;
}

export function buildProblem(ctx: ModelContext, w: WindowSpec, mode: Mode, parts: string[] | undefined): Problem {
  const { H, N, C, dct } = ctx;
  const ci = completionInputs(w.observed, H, N, C, { mode, target: w.target, reference: w.reference, parts, groups: ctx.manifest.groups });
  return {
    cond: dctForward(dct, padObservation(w.observed, H, N, C), C),
    yKnown: dctForward(dct, ci.known, C),
    mask: projectMask(dct, ci.mask, C),
    lateMask: ci.lateMask ? projectMask(dct, ci.lateMask, C) : undefined,
    maskTime: ci.mask,
    lateMaskTime: ci.lateMask,
  };
}

/** Per-window conditioning draws, from their own stream so they never shift the noise. */
export function condDraws(seed: number, windows: number, modTest: number): number[] {
  const rng = new Rng((seed ^ 0x5bd1e995) >>> 0);
  return Array.from({ length: windows }, () => (rng.uniform() < modTest ? 1 : 0));
}

/**
 * cond_per 'sample': which of a window's K samples use the conditioning. Sample k does when
 * floor((k + 1) p + 1/2) > floor(k p + 1/2): round(p K) of them, spread evenly, the first one
 * included when p >= 1/2 (export/predict.py cond_samples is the same).
 */
export function condSamples(K: number, modTest: number): number[] {
  const count = (k: number) => Math.floor(k * modTest + 0.5);
  return Array.from({ length: K }, (_, k) => (count(k + 1) > count(k) ? 1 : 0));
}

/** The rigid mode a request gets: its own, else the manifest's, else 'off'. */
export function rigidModeOf(ctx: ModelContext, req: { rigid?: RigidMode }): RigidMode {
  return req.rigid ?? ctx.manifest.rigid ?? 'off';
}

/** Bone lengths [J] of each window's observed skeleton. */
export function windowLengths(ctx: ModelContext, windows: WindowSpec[]): Float64Array[] {
  return windows.map((w) => observedLengths(w.observed, ctx.H, ctx.manifest.parents));
}

/**
 * Control: the held parts of K samples [K][N][C] (from row `row` of `motion`, in place) set to the reference
 * from frame H on: the channels the problem's time mask (buildProblem's maskTime) marks known there. The
 * DCT-completion holds them only within the DCT's span (the first L coefficients of each channel, plus the
 * last step's completion noise), which a rigid-projected reference leaves: 0.2-1.9 cm per joint on CMU clips.
 */
export function holdParts(ctx: ModelContext, motion: Float64Array, K: number, reference: ArrayLike<number>, maskTime: ArrayLike<number>, row = 0): void {
  const { H, N, C } = ctx;
  for (let k = 0; k < K; k++) {
    const o = (row + k) * N * C;
    for (let i = H * C; i < N * C; i++) if (maskTime[i] === 1) motion[o + i] = reference[i];
  }
}

/**
 * The motions [K][N][C] of final spectra [K][L][C] (a share link's samples), as predict() made them:
 * with `heldExact` (control), the held parts set to the reference from frame H on (holdParts; links made
 * before that say not), then rigid at the end when `rigid` says so: the lengths of the window's
 * observation, its known part (observation, held parts, switch target) kept.
 */
export function motionOfSpectra(ctx: ModelContext, spectra: Float64Array, K: number, w: WindowSpec, mode: Mode, parts: string[] | undefined, rigid: RigidMode, heldExact = false): Float64Array {
  const motion = dctInverse(ctx.dct, spectra, ctx.C, K);
  const hold = heldExact && mode === 'control';
  if (!hold && !rigidAtEnd(rigid)) return motion;
  const keep = buildProblem(ctx, w, mode, parts).maskTime!;
  if (hold) holdParts(ctx, motion, K, w.reference!, keep);
  if (rigidAtEnd(rigid)) projectRigidRows(motion, K, K, ctx.N, ctx.manifest.parents, windowLengths(ctx, [w]), [keep]);
  return motion;
}

export async function predict(model: NoiseModel, ctx: ModelContext, req: PredictRequest): Promise<PredictResult> {
  const problems = req.windows.map((w) => buildProblem(ctx, w, req.mode, req.parts));
  const rigid = rigidModeOf(ctx, req);
  const lengths = rigid === 'off' ? [] : windowLengths(ctx, req.windows);
  const modTest = req.modTest ?? ctx.manifest.mod_test;
  const K = req.samples;
  const condMask = new Float32Array(problems.length * K);
  let condUsed: number[], perSample: number[] | null = null;
  if ((req.condPer ?? ctx.manifest.cond_per ?? 'window') === 'sample') {
    perSample = condSamples(K, modTest);
    const any = perSample.some((u) => u === 1) ? 1 : 0;
    condUsed = problems.map(() => any);
    problems.forEach((_, i) => condMask.set(perSample as number[], i * K));
  } else {
    condUsed = condDraws(req.seed, problems.length, modTest);
    condUsed.forEach((u, i) => condMask.fill(u, i * K, (i + 1) * K));
  }
  const res = await sample({
    model, dct: ctx.dct, C: ctx.C, alphaBar: ctx.alphaBar, problems, samples: K,
    grid: timeGrid(req.steps, ctx.alphaBar, req.grid ?? 'uniform'), step: stepFunction(req.sampler ?? 'ddim'), condMask, lateT: ctx.manifest.late_t, noise: req.noise ?? seededNoise(req.seed),
    onStep: req.onStep, signal: req.signal, trace: req.trace, maxBatch: req.maxBatch,
    clipRadius: req.x0Clip === false ? undefined : ctx.clipRadius ?? undefined,
    rigid: rigidOnX0(rigid) ? { parents: ctx.manifest.parents, lengths } : undefined,
  });
  // control: the held parts are the reference itself, not its DCT-truncated copy
  if (req.mode === 'control') req.windows.forEach((w, wi) => holdParts(ctx, res.motion, K, w.reference!, problems[wi].maskTime!, wi * K));
  // the known part (observation, held parts, switch target) is kept: the constraint wins over the bone length
  if (rigidAtEnd(rigid)) projectRigidRows(res.motion, problems.length * K, K, ctx.N, ctx.manifest.parents, lengths, problems.map((p) => p.maskTime));
  return { motion: res.motion, spectra: res.y, condUsed, condSamples: perSample, problems, rigid, heldExact: req.mode === 'control' };
}

/**
 * Network calls a warm-up makes at least. The WebAssembly engine runs onnxruntime's kernels first as its
 * baseline compiler made them and swaps in optimised code once they have run for a while: in Node
 * (onnxruntime-web, 1 thread, B = 10) the first 4-7 calls of a fresh runtime took 100-400 ms each, the later
 * ones 45-65 ms. A 2-step student's one warm-up prediction (2 calls) left the user's first predictions
 * 2-3x slower than later ones; 8 calls is one prediction of the teacher's default.
 */
export const WARM_UP_CALLS = 8;

/**
 * Warm-up for a freshly loaded model: whole predictions of `batch` samples at the manifest's default
 * steps, sampler and grid (x0 clip as the manifest says), from the rest observation (all zeros), until
 * they have made at least `minCalls` network calls (WARM_UP_CALLS), so the first prediction a user asks
 * for does not pay for onnxruntime's first runs at that batch (its allocations), for the engine's
 * unoptimised first code, or for the sampler's first passes through JavaScript. An aborted `signal`
 * ends it after the network call under way (a user's prediction need not wait for the rest); `onStep`
 * runs after each call (the worker yields to its message queue there: its awaits alone never let a
 * message in, so a prediction asked for would wait for the whole warm-up). Returns the network calls it made.
 */
export async function warmUpPrediction(model: NoiseModel, ctx: ModelContext, batch: number,
  opts: { minCalls?: number; signal?: AbortSignal; onStep?: () => void | Promise<void> } = {}): Promise<number> {
  const m = ctx.manifest;
  const samples = Math.max(1, Math.min(50, Math.round(batch) || 1));
  const minCalls = Math.max(1, Math.round(opts.minCalls ?? WARM_UP_CALLS) || 1);
  let calls = 0;
  const counted: NoiseModel = { eps: (x, t, c, cm, B) => { calls++; return model.eps(x, t, c, cm, B); } };
  for (let r = 0; calls < minCalls && !opts.signal?.aborted; r++) {
    const before = calls;
    try {
      await predict(counted, ctx, {
        windows: [{ observed: new Float64Array(ctx.H * ctx.C) }], mode: 'predict', samples, seed: r,
        steps: m.default_steps, sampler: m.default_sampler, grid: m.default_grid ?? 'uniform', signal: opts.signal,
        onStep: opts.onStep,
      });
    } catch (e) {
      if (opts.signal?.aborted) break;
      throw e;
    }
    if (calls === before) break;                            // a prediction without network calls: nothing to warm
  }
  return calls;
}
