/**
 * The numeric sections of a v1 share link, range-coded. Each section is one
 * walk over its integers that the encoder and the decoder both run: `sym`
 * encodes the value it is given and returns it (encoder), or ignores it and
 * returns the next decoded value (decoder). Predictions and contexts depend
 * only on integers already coded, through +, -, *, / and comparisons, so both
 * sides compute them identically on every engine.
 *
 * Format v1 depends on every detail here: change nothing without a new version.
 */
import { IntModel, RangeDecoder, RangeEncoder, decodeInt, encodeInt } from './range';
import { ShareError } from './error';

export type Sym = (m: IntModel, ctx: number, v: number) => number;

export function encoderSym(enc: RangeEncoder): Sym {
  return (m, ctx, v) => {
    encodeInt(enc, m, ctx, v);
    return v;
  };
}

export function decoderSym(dec: RangeDecoder): Sym {
  return (m, ctx) => decodeInt(dec, m, ctx);
}

/** Number of activity buckets (half octaves of the expected magnitude). */
export const BUCKETS = 48;

/** Half-octave bucket of a non-negative activity a: thresholds 1, 1.5, 2, 3, 4, 6, ... (exact binary fractions). */
export function bucket(a: number): number {
  let b = 0;
  let t = 1;
  while (b < BUCKETS - 1) {
    if (a < t) break;
    b++;
    if (a < t * 1.5) break;
    b++;
    t *= 2;
  }
  return Math.min(b, BUCKETS - 1);
}

/** Adaptive magnitude contexts for one kind of residual: per-lane running mean of |residual|, pulled towards a shared mean. */
class Activity {
  readonly sum: Float64Array;
  readonly count: Float64Array;
  private gSum = 0;
  private gCount = 0;
  constructor(lanes: number, private readonly prior: number, private readonly weight: number) {
    this.sum = new Float64Array(lanes);
    this.count = new Float64Array(lanes);
  }
  ctx(lane: number): number {
    const g = this.gCount > 0 ? this.gSum / this.gCount : this.prior;
    return bucket((this.sum[lane] + this.weight * g) / (this.count[lane] + this.weight));
  }
  see(lane: number, residual: number): void {
    const a = Math.abs(residual);
    this.sum[lane] += a;
    this.count[lane]++;
    this.gSum += a;
    this.gCount++;
  }
}

export interface MotionSpec {
  frames: number;
  channels: number;
  /** Channel c's spatial parent channel (frame 0 is predicted from it), or -1. */
  parent: Int32Array;
  /** Frames below `external.frames` are predicted by these integers [frames][channels] instead. */
  external?: { frames: number; values: ArrayLike<number> };
  /** Order of the temporal predictor, 1..4: frame t from the last `order` frames (polynomial extrapolation). */
  order: number;
  /** Largest magnitude allowed for a value (decoder: anything larger throws 'invalid'). */
  limit: number;
  what: string;
}

/** Polynomial extrapolation of x[t] from x[t-1..t-o] (binomial weights), channel stride C. */
function extrapolate(x: Float64Array, i: number, C: number, o: number): number {
  const a = x[i - C];
  if (o === 1) return a;
  const b = x[i - 2 * C];
  if (o === 2) return 2 * a - b;
  const c = x[i - 3 * C];
  if (o === 3) return 3 * a - 3 * b + c;
  return 4 * a - 6 * b + 4 * c - x[i - 4 * C];
}

export const MAX_ORDER = 4;

/**
 * A motion [T][C] of integers: frame 0 from the parent channel (or the external
 * prediction), later frames by polynomial extrapolation of order min(order, t).
 * Fills and returns `x` (decoder: an empty array of T*C).
 */
export function walkMotion(sym: Sym, spec: MotionSpec, x: Float64Array): Float64Array {
  const { frames: T, channels: C, parent, external, limit } = spec;
  if (!(spec.order >= 1 && spec.order <= MAX_ORDER)) throw new ShareError('invalid', `bad predictor order ${spec.order}`);
  const first = new IntModel(BUCKETS), later = new IntModel(BUCKETS);
  const actFirst = new Activity(C, 256, 2), actLater = new Activity(C, 16, 2);
  const extFrames = external ? external.frames : 0;
  for (let t = 0; t < T; t++) {
    for (let c = 0; c < C; c++) {
      const i = t * C + c;
      let pred: number, m: IntModel, act: Activity;
      if (t < extFrames) {
        pred = external!.values[i];
        m = first;
        act = actFirst;
      } else if (t === 0) {
        pred = parent[c] >= 0 ? x[parent[c]] : 0;
        m = first;
        act = actFirst;
      } else {
        pred = extrapolate(x, i, C, Math.min(spec.order, t));
        m = later;
        act = actLater;
      }
      const r = sym(m, act.ctx(c), x[i] - pred);
      const v = pred + r;
      if (!(Math.abs(v) <= limit)) throw new ShareError('invalid', `this link holds an impossible ${spec.what} (a value of ${v} steps; the most is ${limit})`);
      x[i] = v;
      act.see(c, r);
    }
  }
  return x;
}

/**
 * Spectra [K][L][C] of integers. Value (k, l, c) is predicted by the mean of the
 * earlier samples' values at (l, c), shrunk towards 0 (sum / (count + 1)); its
 * context is the running mean |residual| at (l, c), pulled towards coefficient
 * l's mean over everything coded so far.
 */
export function walkSpectra(sym: Sym, K: number, L: number, C: number, limit: number, y: Float64Array): Float64Array {
  const m = new IntModel(BUCKETS);
  const sumV = new Float64Array(L * C);
  const sumA = new Float64Array(L * C);
  const gA = new Float64Array(L);
  const gN = new Float64Array(L);
  const W = 2;
  for (let k = 0; k < K; k++) {
    for (let l = 0; l < L; l++) {
      for (let c = 0; c < C; c++) {
        const i = (k * L + l) * C + c, j = l * C + c;
        const pred = k > 0 ? Math.round(sumV[j] / (k + 1)) : 0;
        const g = gN[l] > 0 ? gA[l] / gN[l] : l > 0 && gN[l - 1] > 0 ? gA[l - 1] / gN[l - 1] : 64;
        const ctx = bucket((sumA[j] + W * g) / (k + W));
        const r = sym(m, ctx, y[i] - pred);
        const v = pred + r;
        if (!(Math.abs(v) <= limit)) throw new ShareError('invalid', `this link holds an impossible sample (a spectrum value of ${v} steps; the most is ${limit})`);
        y[i] = v;
        const a = Math.abs(r);
        sumV[j] += v;
        sumA[j] += a;
        gA[l] += a;
        gN[l]++;
      }
    }
  }
  return y;
}
