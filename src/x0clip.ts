/**
 * Pose-space x0 clipping (ours, not in the reference): every joint of an x0 estimate's
 * motion that is farther from the root than a rigid skeleton can reach is pulled back
 * along its direction to that radius. It keeps out-of-distribution inputs (retargeted BVH)
 * from blowing up at the high-noise steps, where x0 = (x - sqrt(1 - ab) eps) / sqrt(ab)
 * divides by sqrt(ab) = 0.0125 at t = 991. Port of export/diffusion.py `clip_radius`, `clip_x0`.
 */
import { type Dct, dctForward, dctInverse } from './dct';

/** Per non-root joint: margin x the length of its bone chain to the root (metres). */
export function clipRadius(parents: ArrayLike<number>, boneLengths: ArrayLike<number>, margin: number): Float64Array {
  const J = parents.length;
  if (boneLengths.length !== J) throw new RangeError(`bone lengths must have ${J} entries, got ${boneLengths.length}`);
  if (!(margin > 0) || !Number.isFinite(margin)) throw new RangeError(`the clip margin must be a positive number, got ${margin}`);
  const chain = new Float64Array(J);
  for (let j = 1; j < J; j++) {
    const p = parents[j];
    if (!(p >= 0 && p < j)) throw new RangeError(`parents must list each joint after its parent; joint ${j} has parent ${p}`);
    chain[j] = chain[p] + boneLengths[j];
  }
  return chain.slice(1).map((c) => margin * c);
}

/**
 * Clip the spectra x0 [B][L][C] in place (C = 3 x radius.length): returns how many
 * (row, frame, joint) points were pulled in. A spectrum with nothing to clip is left untouched.
 */
export function clipX0(dct: Dct, x0: Float64Array, C: number, B: number, radius: ArrayLike<number>): number {
  const { N, L } = dct;
  const J = C / 3;
  if (radius.length !== J) throw new RangeError(`clip radius must have ${J} entries, got ${radius.length}`);
  let clipped = 0;
  const pose = new Float64Array(N * C);
  for (let b = 0; b < B; b++) {
    const spec = x0.subarray(b * L * C, (b + 1) * L * C);
    dctInverse(dct, spec, C, 1, pose);
    let any = false;
    for (let f = 0; f < N; f++) {
      for (let j = 0; j < J; j++) {
        const o = f * C + 3 * j;
        const d = Math.hypot(pose[o], pose[o + 1], pose[o + 2]);
        if (d > radius[j]) {
          const s = radius[j] / d;
          pose[o] *= s;
          pose[o + 1] *= s;
          pose[o + 2] *= s;
          clipped++;
          any = true;
        }
      }
    }
    if (any) spec.set(dctForward(dct, pose, C, 1));
  }
  return clipped;
}
