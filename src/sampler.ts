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
import { type GridKind, timeGrid } from './schedule';
import { Rng } from './rng';
import { clipX0 } from './x0clip';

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
  steps: number;
  sampler?: SamplerKind;
  /** Time grid (default: the reference's uniform DDIM grid). */
  grid?: GridKind;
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
}

export interface SampleResult {
  /** Final spectra [B][L][C]. */
  y: Float64Array;
  /** Final motions [B][N][C] = D^-1[:, :L] y. */
  motion: Float64Array;
}

export async function sample(o: SampleOptions): Promise<SampleResult> {
  const { dct, C, alphaBar: ab, problems, samples: K, steps } = o;
  const kind = o.sampler ?? 'ddim';
  if (!SAMPLERS.includes(kind)) throw new RangeError(`unknown sampler "${kind}"; valid: ${SAMPLERS.join(', ')}`);
  if (!Number.isInteger(K) || K < 1) throw new RangeError(`samples must be a positive integer, got ${K}`);
  const grid = timeGrid(steps, ab.length, o.grid ?? 'uniform');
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
  let x = Float64Array.from(o.noise.initial(B * LC));
  if (x.length !== B * LC) throw new RangeError('initial noise has the wrong size');
  let x0Prev: Float64Array | null = null;
  let hPrev = 0;
  let masksPrev: MaskProjection[] | null = null;
  const diff = new Float64Array(L);
  for (let n = 0; n < steps; n++) {
    o.signal?.throwIfAborted();
    const i = steps - 1 - n;
    const t = grid.t[i], tp = grid.prev[i];
    const abT = ab[t], abP = ab[tp];
    const eps = await runModel(o, x, t, cond32, condMask, B, LC);
    o.signal?.throwIfAborted();
    const x0 = new Float64Array(B * LC);
    const sqT = Math.sqrt(abT), sq1T = Math.sqrt(1 - abT);
    for (let j = 0; j < x0.length; j++) x0[j] = (x[j] - sq1T * eps[j]) / sqT; // Eq. 4
    // with clipping, DDIM steps along the clipped estimate: eps re-derived from it
    const epsStep: ArrayLike<number> = o.clipRadius && clipX0(dct, x0, C, B, o.clipRadius) > 0
      ? Float64Array.from(x0, (v, j) => (x[j] - sqT * v) / sq1T) : eps;
    const masks = problems.map((p) => (p.lateMask && t <= lateT ? p.lateMask : p.mask));
    const next = new Float64Array(B * LC);
    if (kind === 'ddim') {
      const a = Math.sqrt(abP), s = Math.sqrt(1 - abP);
      for (let j = 0; j < next.length; j++) next[j] = a * x0[j] + s * epsStep[j];
    } else {
      for (let b = 0; b < B; b++) mergeSpectrum(masks[Math.floor(b / K)], x0, yKnown, b * LC, b * LC, diff);
      const aS = sqT, sS = sq1T, aT = Math.sqrt(abP), sT = Math.sqrt(1 - abP);
      const h = Math.log(aT / sT) - Math.log(aS / sS);
      const last = n === steps - 1;
      const em = Math.expm1(-h);
      // first order (= DDIM) at the start, on the last step of short runs, and where
      // the mask changes (switch: the x0 history belongs to another problem)
      const changed = masksPrev !== null && masks.some((m, k) => m !== masksPrev![k]);
      if (x0Prev === null || (last && steps < 15) || changed) {
        for (let j = 0; j < next.length; j++) next[j] = (sT / sS) * x[j] - aT * em * x0[j];
      } else {
        const r = hPrev / h;
        const c1 = 1 + 1 / (2 * r), c2 = 1 / (2 * r);
        for (let j = 0; j < next.length; j++) next[j] = (sT / sS) * x[j] - aT * em * (c1 * x0[j] - c2 * x0Prev[j]);
      }
      x0Prev = x0;
      hPrev = h;
      masksPrev = masks;
    }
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
    for (let b = 0; b < B; b++) mergeSpectrum(masks[Math.floor(b / K)], next, a, b * LC, b * LC, diff); // Eq. 6-7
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
