/**
 * Choosing the spectrum step of a link: the largest uniform step q (a whole
 * number of 0.1 micrometre units) for which every sample, frame and joint
 * reconstructs within the error target, measured on this link's own samples.
 */
import { type Dct } from '../dct';

/** Steps are stored as integers: q = code / Q_PER_METRE. */
export const Q_PER_METRE = 1e7;
export const Q_CODE_MAX = 1_000_000;

export interface StepChoice {
  code: number;
  /** Quantised spectra, integers [K][L][C]. */
  ints: Float64Array;
  /** Largest 3D world error of any sample, frame and joint, in metres. */
  maxError: number;
}

/**
 * Largest 3D error (metres) of the world positions that spectra `ints * q`
 * reconstruct, against `y`, with the root displaced by `rootDelta`; stops
 * early (returning the first error found above `stopAbove`).
 */
export function reconstructionError(dct: Dct, y: ArrayLike<number>, ints: ArrayLike<number>, q: number, K: number, C: number, rootDelta: ArrayLike<number>, stopAbove = Infinity): number {
  const { N, L, inv } = dct;
  const J1 = C / 3;
  const e = new Float64Array(L * C);
  const rx = rootDelta[0], ry = rootDelta[1], rz = rootDelta[2];
  let worst = Math.hypot(rx, ry, rz);
  if (worst > stopAbove) return worst;
  const lim2 = stopAbove * stopAbove;
  let worst2 = worst * worst;
  for (let k = 0; k < K; k++) {
    const o = k * L * C;
    for (let i = 0; i < L * C; i++) e[i] = ints[o + i] * q - y[o + i];
    for (let f = 0; f < N; f++) {
      const row = f * L;
      for (let j = 0; j < J1; j++) {
        let ex = rx, ey = ry, ez = rz;
        for (let l = 0; l < L; l++) {
          const w = inv[row + l];
          const b = l * C + 3 * j;
          ex += w * e[b];
          ey += w * e[b + 1];
          ez += w * e[b + 2];
        }
        const d2 = ex * ex + ey * ey + ez * ez;
        if (d2 > worst2) {
          worst2 = d2;
          if (d2 > lim2) return Math.sqrt(d2);
        }
      }
    }
  }
  return Math.sqrt(worst2);
}

/**
 * Rounds y / q, then, joint by joint, nudges single coefficients by one step
 * (greedy minimax, at most `maxFixes` per joint) until every frame of that
 * joint is within `target`; false as soon as some joint cannot be.
 */
export function quantiseWithin(dct: Dct, y: ArrayLike<number>, q: number, K: number, C: number, rootDelta: ArrayLike<number>, target: number, out: Float64Array, maxFixes = 64): boolean {
  for (let i = 0; i < K * dct.L * C; i++) out[i] = Math.round(y[i] / q);
  const scratch = { e: [new Float64Array(dct.N), new Float64Array(dct.N), new Float64Array(dct.N)], res: new Float64Array(3 * dct.L) };
  for (let k = 0; k < K; k++) {
    for (let j = 0; j < C / 3; j++) if (!fixJoint(dct, y, q, k * dct.L * C, 3 * j, C, rootDelta, target * target, out, maxFixes, scratch)) return false;
  }
  return true;
}

/** One joint (channels c0..c0+2) of the spectrum at offset o. */
function fixJoint(dct: Dct, y: ArrayLike<number>, q: number, o: number, c0: number, C: number, rootDelta: ArrayLike<number>, t2: number, out: Float64Array, maxFixes: number, scratch: { e: Float64Array[]; res: Float64Array }): boolean {
  const { N, L, inv } = dct;
  const { e, res } = scratch;
  const [ex, ey, ez] = e;
  for (let d = 0; d < 3; d++) for (let l = 0; l < L; l++) res[d * L + l] = out[o + l * C + c0 + d] * q - y[o + l * C + c0 + d];
  let worst = 0, wf = 0;
  for (let f = 0; f < N; f++) {
    for (let d = 0; d < 3; d++) {
      let s = rootDelta[d];
      for (let l = 0; l < L; l++) s += inv[f * L + l] * res[d * L + l];
      e[d][f] = s;
    }
    const n2 = ex[f] * ex[f] + ey[f] * ey[f] + ez[f] * ez[f];
    if (n2 > worst) {
      worst = n2;
      wf = f;
    }
  }
  for (let fixes = 0; worst > t2; fixes++) {
    if (fixes >= maxFixes) return false;
    // the one-step change of one coefficient that most lowers this joint's worst frame
    let best = worst, bd = -1, bl = -1, bs = 0, bf = 0;
    for (let d = 0; d < 3; d++) {
      const ed = e[d];
      for (let l = 0; l < L; l++) {
        const w0 = inv[wf * L + l];
        if (w0 === 0) continue;
        const s = ed[wf] * w0 > 0 ? -q : q;
        let m = 0, mf = 0;
        for (let f = 0; f < N; f++) {
          const v = ed[f] + s * inv[f * L + l];
          const n2 = ex[f] * ex[f] + ey[f] * ey[f] + ez[f] * ez[f] - ed[f] * ed[f] + v * v;
          if (n2 > m) {
            m = n2;
            mf = f;
            if (m >= best) break;
          }
        }
        if (m < best) {
          best = m;
          bd = d;
          bl = l;
          bs = s;
          bf = mf;
        }
      }
    }
    if (bd < 0) return false;
    const ed = e[bd];
    for (let f = 0; f < N; f++) ed[f] += bs * inv[f * L + bl];
    out[o + bl * C + c0 + bd] += bs > 0 ? 1 : -1;
    worst = best;
    wf = bf;
  }
  return true;
}

/**
 * The largest step code (within 0.1 %) for which quantiseWithin brings every
 * joint within `target`, bisected from one that plain rounding is guaranteed
 * to pass; the result is checked by reconstructionError.
 */
export function chooseStep(dct: Dct, y: ArrayLike<number>, K: number, C: number, rootDelta: ArrayLike<number>, target: number): StepChoice {
  const { N, L, inv } = dct;
  const rootErr = Math.hypot(rootDelta[0], rootDelta[1], rootDelta[2]);
  // worst case of plain rounding: every coefficient off by q/2 with the sign that hurts, in all three axes
  let gain = 0;
  for (let f = 0; f < N; f++) {
    let s = 0;
    for (let l = 0; l < L; l++) s += Math.abs(inv[f * L + l]);
    gain = Math.max(gain, s);
  }
  const budget = Math.max(target - rootErr, 0);
  const ints = new Float64Array(K * L * C);
  const passes = (code: number): boolean => quantiseWithin(dct, y, code / Q_PER_METRE, K, C, rootDelta, target, ints);
  let lo = Math.min(Q_CODE_MAX, Math.max(1, Math.floor((0.999 * 2 * budget * Q_PER_METRE) / (Math.sqrt(3) * gain))));
  while (lo > 1 && !passes(lo)) lo = Math.max(1, Math.floor(lo / 2));
  let hi = Math.min(Q_CODE_MAX, lo * 4);
  while (hi < Q_CODE_MAX && passes(hi)) {
    lo = hi;
    hi = Math.min(Q_CODE_MAX, hi * 4);
  }
  if (hi === Q_CODE_MAX && passes(hi)) lo = hi;
  while (hi - lo > Math.max(1, Math.floor(lo / 1000))) {
    const mid = Math.floor((lo + hi) / 2);
    if (passes(mid)) lo = mid;
    else hi = mid;
  }
  passes(lo);
  const maxError = reconstructionError(dct, y, ints, lo / Q_PER_METRE, K, C, rootDelta);
  return { code: lo, ints: ints.slice(), maxError };
}
