/**
 * Pose-space x0 clipping (ours, not in the reference): every joint of an x0 estimate's
 * motion that is farther from the root than a rigid skeleton can reach is pulled back
 * along its direction to that radius. It keeps out-of-distribution inputs (retargeted BVH)
 * from blowing up at the high-noise steps, where x0 = (x - sqrt(1 - ab) eps) / sqrt(ab)
 * divides by sqrt(ab) = 0.0125 at t = 991. Port of export/diffusion.py `clip_radius`, `clip_x0`.
 */
import type { Dct } from './dct';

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

/** Coefficients summed between two checks of a frame's partial bound (clipX0). */
const SEGMENT = 4;

/**
 * Clip the spectra x0 [B][L][C] in place (C = 3 x radius.length): returns how many
 * (row, frame, joint) points were pulled in. A spectrum with nothing to clip is left untouched.
 *
 * Cost: a joint is transformed only when a cheap bound says it may need clipping, and within it a
 * frame's position is summed a few coefficients at a time until the partial sum plus a bound on the
 * remaining coefficients shows it inside its radius (smooth motion: after the first few). A joint
 * that needs clipping is corrected by the forward transform of its clipped frames' displacements
 * alone: x0 + D[:L] (clip(p) - p) = D[:L] clip(p), since D[:L] D[:L]^T = I.
 */
export function clipX0(dct: Dct, x0: Float64Array, C: number, B: number, radius: ArrayLike<number>): number {
  const { N, L, inv, fwd } = dct;
  const J = C / 3;
  if (radius.length !== J) throw new RangeError(`clip radius must have ${J} entries, got ${radius.length}`);
  // |pose_j(f)| <= max|D^-1[:, 0]| |y_0j| + max|D^-1[:, 1:]| sum_{k>=1} |y_kj| (the mean pose plus the
  // motion around it): joints under that bound cannot need clipping, and the DCT acts on each channel
  // on its own, so only the joints over it are transformed (3 columns each)
  let maxInv0 = 0, maxInv = 0;
  for (let i = 0; i < N; i++) {
    maxInv0 = Math.max(maxInv0, Math.abs(inv[i * L]));
    for (let k = 1; k < L; k++) maxInv = Math.max(maxInv, Math.abs(inv[i * L + k]));
  }
  let clipped = 0;
  // suffix[k] = sum_{m>=k} |y_mj| of the joint at hand; the clipped frames' indices and displacements
  const suffix = new Float64Array(L + 1);
  const hitAt = new Int32Array(N);
  const dx = new Float64Array(N), dy = new Float64Array(N), dz = new Float64Array(N);
  for (let b = 0; b < B; b++) {
    const so = b * L * C;
    for (let j = 0; j < J; j++) {
      const cj = so + 3 * j;
      suffix[L] = 0;
      for (let k = L - 1; k >= 1; k--) {
        const o = cj + k * C;
        suffix[k] = suffix[k + 1] + Math.sqrt(x0[o] * x0[o] + x0[o + 1] * x0[o + 1] + x0[o + 2] * x0[o + 2]);
      }
      const r = radius[j];
      if (maxInv0 * Math.sqrt(x0[cj] * x0[cj] + x0[cj + 1] * x0[cj + 1] + x0[cj + 2] * x0[cj + 2]) + maxInv * suffix[1] <= r) continue;
      const r2 = r * r;
      let hits = 0;
      for (let i = 0; i < N; i++) {
        let ax = 0, ay = 0, az = 0;
        const row = i * L;
        let k = 0;
        let inside = false;
        while (k < L) {
          const end = Math.min(L, k + SEGMENT);
          for (; k < end; k++) {
            const w = inv[row + k], o = cj + k * C;
            ax += w * x0[o];
            ay += w * x0[o + 1];
            az += w * x0[o + 2];
          }
          if (k < L && Math.sqrt(ax * ax + ay * ay + az * az) + maxInv * suffix[k] <= r) {
            inside = true;
            break;
          }
        }
        if (inside) continue;
        const d2 = ax * ax + ay * ay + az * az;
        if (d2 > r2) {
          const shrink = r / Math.sqrt(d2) - 1;
          hitAt[hits] = i;
          dx[hits] = shrink * ax; dy[hits] = shrink * ay; dz[hits] = shrink * az;
          hits++;
        }
      }
      if (!hits) continue;
      clipped += hits;
      for (let k = 0; k < L; k++) {
        let sx = 0, sy = 0, sz = 0;
        const fr = k * N;
        for (let h = 0; h < hits; h++) {
          const w = fwd[fr + hitAt[h]];
          sx += w * dx[h]; sy += w * dy[h]; sz += w * dz[h];
        }
        const o = cj + k * C;
        x0[o] += sx; x0[o + 1] += sy; x0[o + 2] += sz;
      }
    }
  }
  return clipped;
}
