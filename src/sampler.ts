/**
 * The masked samplers of HumanMAC in DCT space: DDIM (eta 0, Algorithm 2 of the
 * paper) and DPM-Solver++(2M), each followed by DCT-completion after every step.
 * Port of export/diffusion.py and export/samplers.py; the parity tests replay
 * the Python traces through this file.
 *
 * Layout: B = problems x K rows, row b = problem * K + sample; spectra
 * [B][L][C], motions [B][N][C]. Noise comes in from a NoiseSource (seeded or
 * injected), progress leaves through `onStep`.
 */
import { type Dct, dctInverse } from './dct';
import { type MaskProjection, mergeSpectrum } from './completion';
import type { TimeGrid } from './schedule';
import { Rng } from './rng';
import { clipX0 } from './x0clip';
import { projectRigidSpectra } from './rigid';

/** The noise network: eps for a batch of B rows. */
export interface NoiseModel {
  eps(x: Float32Array, t: Int32Array, cond: Float32Array, condMask: Float32Array, batch: number): Promise<Float32Array>;
}

export type SamplerKind = 'ddim' | 'dpmpp';
export const SAMPLERS: SamplerKind[] = ['ddim', 'dpmpp'];

/** One window to complete. */
export interface Problem {
  /** Spectrum of the padded observation [L][C] (the network's condition). */
  cond: ArrayLike<number>;
  /** Spectrum of the known motion [L][C]. */
  yKnown: ArrayLike<number>;
  mask: MaskProjection;
  /** Used once t <= lateT (switch: the observation mask alone). */
  lateMask?: MaskProjection;
  /** Time-domain masks, only needed for `trace`. */
  maskTime?: Float64Array;
  lateMaskTime?: Float64Array;
}

export interface NoiseSource {
  /** x_T for all rows, B*L*C normals. */
  initial(n: number): ArrayLike<number>;
  /** The completion noise of step n (in sampling order), B*L*C normals. */
  step(n: number, size: number): ArrayLike<number>;
}

export function seededNoise(seed: number): NoiseSource {
  const rng = new Rng(seed);
  return { initial: (n) => rng.normals(n), step: (_i, n) => rng.normals(n) };
}

export interface StepInfo {
  /** 0-based index in sampling order. */
  step: number;
  steps: number;
  t: number;
  tPrev: number;
  /** The sample after completion [B][L][C]. */
  x: Float64Array;
  /** The x0 estimate [B][L][C] (DPM-Solver++: after imposing the known part). */
  x0: Float64Array;
  eps: Float32Array;
  /** trace only: the noised known motion (Eq. 5) and the denoised motion (Eq. 6) before merging, [B][N][C]. */
  known?: Float64Array;
  unknown?: Float64Array;
}

export interface SampleOptions {
  model: NoiseModel;
  dct: Dct;
  C: number;
  alphaBar: Float64Array;
  problems: Problem[];
  samples: number;
  /** The time grid, walked from its top step down (`timeGrid` in schedule.ts). */
  grid: TimeGrid;
  /** What one step does with the network's eps (`stepFunction`: DDIM or DPM-Solver++). */
  step: StepFn;
  /** Per row (B values): 1 = conditioned. */
  condMask: ArrayLike<number>;
  lateT?: number;
  noise: NoiseSource;
  onStep?: (info: StepInfo) => void | Promise<void>;
  signal?: AbortSignal;
  trace?: boolean;
  /** Rows per network call (default: all B at once). */
  maxBatch?: number;
  /** Pose-space x0 clipping: one radius per non-root joint (x0clip.ts `clipRadius`); absent = off. */
  clipRadius?: ArrayLike<number>;
  /**
   * Rigid x0 projection (rigid.ts): every x0 estimate's bones at these lengths, [problems][J], for
   * the skeleton `parents`. It replaces the clip (a rigid skeleton is within reach by construction).
   */
  rigid?: { parents: ArrayLike<number>; lengths: ArrayLike<number>[] };
}

export interface SampleResult {
  /** Final spectra [B][L][C]. */
  y: Float64Array;
  /** Final motions [B][N][C] = D^-1[:, :L] y. */
  motion: Float64Array;
}

/** A step's result: the sample at t_prev (before completion) and the x0 estimate it stepped along. */
export interface StepOut {
  x: Float64Array;
  x0: Float64Array;
}

/** What the loop tells a step function about the step from t to t_prev. */
export interface StepAt {
  /** 0-based index in sampling order, of `steps`. */
  n: number;
  steps: number;
  abT: number;
  abPrev: number;
  /** Clips an x0 estimate in place (pose-space x0 clipping); true when a joint moved. Absent = no clipping. */
  clip?: (x0: Float64Array) => boolean;
  /** Imposes the clean known motion on an x0 estimate in place, with this step's masks. */
  impose: (x0: Float64Array) => void;
  /** The masks differ from the previous step's (switch: the target was released). */
  masksChanged: boolean;
}

/** One sampler step: x_t and the network's eps in, x_{t_prev} (before completion) and x0 out. */
export type StepFn = (x: Float64Array, eps: ArrayLike<number>, at: StepAt) => StepOut;

/** x0 = (x_t - sqrt(1 - ab_t) eps) / sqrt(ab_t) (Eq. 4). */
function x0Of(x: Float64Array, eps: ArrayLike<number>, abT: number): Float64Array {
  const sqT = Math.sqrt(abT), sq1T = Math.sqrt(1 - abT);
  const x0 = new Float64Array(x.length);
  for (let j = 0; j < x0.length; j++) x0[j] = (x[j] - sq1T * eps[j]) / sqT;
  return x0;
}

/**
 * One DDIM step with eta = 0 (port of diffusion.py `ddim_step`):
 * 1. x0 = (x_t - sqrt(1 - ab_t) eps) / sqrt(ab_t) (Eq. 4);
 * 2. with `clip`, x0 is clipped and eps re-derived from it, so the step stays on the DDIM path of the clipped estimate;
 * 3. x_{t_prev} = sqrt(ab_prev) x0 + sqrt(1 - ab_prev) eps.
 */
export function ddimStep(x: Float64Array, eps: ArrayLike<number>, abT: number, abPrev: number, clip?: (x0: Float64Array) => boolean): StepOut {
  const x0 = x0Of(x, eps, abT);
  const sqT = Math.sqrt(abT), sq1T = Math.sqrt(1 - abT);
  const next = new Float64Array(x.length);
  const a = Math.sqrt(abPrev), s = Math.sqrt(1 - abPrev);
  if (clip && clip(x0)) {
    // eps re-derived from the clipped x0 (a plain loop: Float64Array.from with a callback was a hot spot)
    for (let j = 0; j < next.length; j++) next[j] = a * x0[j] + s * ((x[j] - sqT * x0[j]) / sq1T);
  } else {
    for (let j = 0; j < next.length; j++) next[j] = a * x0[j] + s * eps[j];
  }
  return { x: next, x0 };
}

/** The previous step of a DPM-Solver++(2M) run: its x0 estimate and its step h in log-SNR. */
export interface DpmppHistory {
  x0: Float64Array;
  h: number;
}

/**
 * One DPM-Solver++(2M) step in data-prediction form (port of samplers.py `sample_dpmpp_2m`'s loop body),
 * with x0 given (already clipped and with the known part imposed):
 * h = lambda_{t_prev} - lambda_t with lambda = log(alpha / sigma);
 * first order (D = x0, the DDIM step) without `prev`, else D = (1 + 1/2r) x0 - (1/2r) x0_prev with r = h_prev / h;
 * x_{t_prev} = (sigma_prev / sigma_t) x_t - alpha_prev expm1(-h) D. Returns h for the next step.
 */
export function dpmppStep(x: Float64Array, x0: Float64Array, abT: number, abPrev: number, prev: DpmppHistory | null): StepOut & { h: number } {
  const aS = Math.sqrt(abT), sS = Math.sqrt(1 - abT), aT = Math.sqrt(abPrev), sT = Math.sqrt(1 - abPrev);
  const h = Math.log(aT / sT) - Math.log(aS / sS);
  const em = Math.expm1(-h);
  const next = new Float64Array(x.length);
  if (prev === null) {
    for (let j = 0; j < next.length; j++) next[j] = (sT / sS) * x[j] - aT * em * x0[j];
  } else {
    const r = prev.h / h;
    const c1 = 1 + 1 / (2 * r), c2 = 1 / (2 * r);
    const xp = prev.x0;
    for (let j = 0; j < next.length; j++) next[j] = (sT / sS) * x[j] - aT * em * (c1 * x0[j] - c2 * xp[j]);
  }
  return { x: next, x0, h };
}

/** The DDIM step function. */
export const ddim: StepFn = (x, eps, at) => ddimStep(x, eps, at.abT, at.abPrev, at.clip);

/**
 * A DPM-Solver++(2M) step function for one run (it keeps the previous x0): the known part is imposed on each
 * x0 estimate; first order at the start, on the last step of short runs (< 15 steps), and where the mask
 * changes (switch: the x0 history belongs to another problem).
 */
export function dpmpp(): StepFn {
  let prev: DpmppHistory | null = null;
  return (x, eps, at) => {
    const x0 = x0Of(x, eps, at.abT);
    at.clip?.(x0);
    at.impose(x0);
    const first = prev === null || (at.n === at.steps - 1 && at.steps < 15) || at.masksChanged;
    const out = dpmppStep(x, x0, at.abT, at.abPrev, first ? null : prev);
    prev = { x0, h: out.h };
    return { x: out.x, x0 };
  };
}

/** The step function of a sampler, fresh for one run. */
export function stepFunction(kind: SamplerKind): StepFn {
  if (kind === 'ddim') return ddim;
  if (kind === 'dpmpp') return dpmpp();
  throw new RangeError(`unknown sampler "${kind}"; valid: ${SAMPLERS.join(', ')}`);
}

/** The one sampling loop: for each step of the grid, top down, eps from the network, `step`, then DCT-completion. */
export async function sample(o: SampleOptions): Promise<SampleResult> {
  const { dct, C, alphaBar: ab, problems, samples: K, grid } = o;
  if (!Number.isInteger(K) || K < 1) throw new RangeError(`samples must be a positive integer, got ${K}`);
  const steps = grid.t.length;
  if (steps < 1 || grid.prev.length !== steps) throw new RangeError('the time grid needs as many previous timesteps as timesteps, at least one');
  const { L } = dct;
  const LC = L * C;
  const B = problems.length * K;
  if (o.condMask.length !== B) throw new RangeError(`condMask must have ${B} entries`);
  const lateT = o.lateT ?? 200;
  const cond32 = new Float32Array(B * LC);
  const yKnown = new Float64Array(B * LC);
  problems.forEach((p, pi) => {
    for (let k = 0; k < K; k++) {
      cond32.set(Float32Array.from(p.cond), (pi * K + k) * LC);
      yKnown.set(p.yKnown, (pi * K + k) * LC);
    }
  });
  const condMask = Float32Array.from(o.condMask);
  let x: Float64Array = Float64Array.from(o.noise.initial(B * LC));
  if (x.length !== B * LC) throw new RangeError('initial noise has the wrong size');
  const radius = o.clipRadius;
  const rigid = o.rigid;
  const clip = rigid
    ? (x0: Float64Array) => { projectRigidSpectra(dct, x0, C, B, K, rigid.parents, rigid.lengths); return true; }
    : radius ? (x0: Float64Array) => clipX0(dct, x0, C, B, radius) > 0 : undefined;
  let masksPrev: MaskProjection[] | null = null;
  for (let n = 0; n < steps; n++) {
    o.signal?.throwIfAborted();
    const i = steps - 1 - n;
    const t = grid.t[i], tp = grid.prev[i];
    const abP = ab[tp];
    const eps = await runModel(o, x, t, cond32, condMask, B, LC);
    o.signal?.throwIfAborted();
    const masks = problems.map((p) => (p.lateMask && t <= lateT ? p.lateMask : p.mask));
    const impose = (x0: Float64Array) => {
      for (let b = 0; b < B; b++) mergeSpectrum(masks[Math.floor(b / K)], x0, yKnown, b * LC, b * LC);
    };
    const masksChanged = masksPrev !== null && masks.some((m, k) => m !== masksPrev![k]);
    const { x: next, x0 } = o.step(x, eps, { n, steps, abT: ab[t], abPrev: abP, clip, impose, masksChanged });
    masksPrev = masks;
    // DCT-completion at t_prev: a = sqrt(ab_prev) y_known + sqrt(1 - ab_prev) z (Eq. 5)
    const z = o.noise.step(n, B * LC);
    if (z.length !== B * LC) throw new RangeError(`noise of step ${n} has the wrong size`);
    const a = new Float64Array(B * LC);
    const ka = Math.sqrt(abP), kz = Math.sqrt(1 - abP);
    for (let j = 0; j < a.length; j++) a[j] = ka * yKnown[j] + kz * z[j];
    let known: Float64Array | undefined, unknown: Float64Array | undefined;
    if (o.trace) {
      known = dctInverse(dct, a, C, B);
      unknown = dctInverse(dct, next, C, B);
    }
    for (let b = 0; b < B; b++) mergeSpectrum(masks[Math.floor(b / K)], next, a, b * LC, b * LC); // Eq. 6-7
    x = next;
    if (o.onStep) await o.onStep({ step: n, steps, t, tPrev: tp, x, x0, eps, known, unknown });
  }
  return { y: x, motion: dctInverse(dct, x, C, B) };
}

async function runModel(o: SampleOptions, x: Float64Array, t: number, cond: Float32Array, condMask: Float32Array, B: number, LC: number): Promise<Float32Array> {
  const max = o.maxBatch && o.maxBatch > 0 ? o.maxBatch : B;
  const x32 = Float32Array.from(x);
  if (max >= B) return check(await o.model.eps(x32, new Int32Array(B).fill(t), cond, condMask, B), B * LC);
  const out = new Float32Array(B * LC);
  for (let s = 0; s < B; s += max) {
    const nb = Math.min(max, B - s);
    const part = await o.model.eps(x32.subarray(s * LC, (s + nb) * LC), new Int32Array(nb).fill(t),
      cond.subarray(s * LC, (s + nb) * LC), condMask.subarray(s, s + nb), nb);
    out.set(check(part, nb * LC), s * LC);
  }
  return out;
}

function check(eps: Float32Array, n: number): Float32Array {
  if (eps.length !== n) throw new Error(`the model returned ${eps.length} values, expected ${n}`);
  return eps;
}
