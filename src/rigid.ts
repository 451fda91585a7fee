/**
 * Rigid skeletons (ours, not in the reference): every bone of a sample keeps the length it
 * has in the observed skeleton. HumanMAC diffuses joint positions, so nothing in the model
 * holds a bone's length. `projectRigid` keeps each bone's direction, takes its length from
 * the observation and rebuilds the pose by forward kinematics from the root. It acts on the
 * final samples ('end'), on every step's x0 estimate ('x0': the step then follows the
 * projected estimate), on both, or not at all ('off', the paper's protocol).
 * Port of export/rigid.py.
 *
 * Model space: joints 1..J-1 relative to the root, which sits at the origin; C = 3 (J - 1).
 */
import type { Dct } from './dct';

export type RigidMode = 'off' | 'end' | 'x0' | 'both';
export const RIGID_MODES: readonly RigidMode[] = Object.freeze(['off', 'end', 'x0', 'both'] as RigidMode[]);

export function isRigidMode(v: unknown): v is RigidMode {
  return typeof v === 'string' && (RIGID_MODES as readonly string[]).includes(v);
}
export const rigidAtEnd = (m: RigidMode): boolean => m === 'end' || m === 'both';
export const rigidOnX0 = (m: RigidMode): boolean => m === 'x0' || m === 'both';

function checkParents(parents: ArrayLike<number>): void {
  for (let j = 1; j < parents.length; j++) {
    const p = parents[j];
    if (!(p >= 0 && p < j)) throw new RangeError(`parents must list each joint after its parent; joint ${j} has parent ${p}`);
  }
}

/** Joint j's coordinate d of the pose at `base` (the root, j = 0, is the origin). */
function at(m: ArrayLike<number>, base: number, j: number, d: number): number {
  return j === 0 ? 0 : m[base + 3 * (j - 1) + d];
}

/** Bone lengths [J] (index 0: 0) of `frames` observed poses [frames][C]: each bone's mean length. */
export function observedLengths(observed: ArrayLike<number>, frames: number, parents: ArrayLike<number>): Float64Array {
  checkParents(parents);
  const J = parents.length, C = 3 * (J - 1);
  if (observed.length < frames * C || frames < 1) throw new RangeError(`the observation needs ${frames} frames of ${C} channels`);
  const out = new Float64Array(J);
  for (let f = 0; f < frames; f++) {
    const b = f * C;
    for (let j = 1; j < J; j++) {
      const p = parents[j];
      const dx = at(observed, b, j, 0) - at(observed, b, p, 0), dy = at(observed, b, j, 1) - at(observed, b, p, 1), dz = at(observed, b, j, 2) - at(observed, b, p, 2);
      out[j] += Math.sqrt(dx * dx + dy * dy + dz * dz);
    }
  }
  for (let j = 1; j < J; j++) out[j] /= frames;
  return out;
}

/**
 * Project `frames` poses [frames][C] starting at `offset` in place: each bone keeps its direction
 * (a zero-length bone points up, +z) and takes its length from `lengths` [J]. `keep` [frames][C]
 * (a completion mask): a joint whose channels are 1 there stays where it is (the observation, a
 * held body part, a switch target), and its children are placed from it.
 */
export function projectRigid(motion: Float64Array, offset: number, frames: number, parents: ArrayLike<number>, lengths: ArrayLike<number>, keep?: ArrayLike<number>): void {
  const J = parents.length, C = 3 * (J - 1);
  if (lengths.length !== J) throw new RangeError(`bone lengths must have ${J} entries, got ${lengths.length}`);
  const orig = new Float64Array(C);
  for (let f = 0; f < frames; f++) {
    const b = offset + f * C;
    orig.set(motion.subarray(b, b + C));
    for (let j = 1; j < J; j++) {
      const p = parents[j];
      const dx = at(orig, 0, j, 0) - at(orig, 0, p, 0), dy = at(orig, 0, j, 1) - at(orig, 0, p, 1), dz = at(orig, 0, j, 2) - at(orig, 0, p, 2);
      const n = Math.sqrt(dx * dx + dy * dy + dz * dz);
      const l = lengths[j];
      const o = b + 3 * (j - 1);
      if (keep && keep[f * C + 3 * (j - 1)] === 1) continue;
      const px = at(motion, b, p, 0), py = at(motion, b, p, 1), pz = at(motion, b, p, 2);
      if (n > 1e-12) {
        motion[o] = px + (l * dx) / n;
        motion[o + 1] = py + (l * dy) / n;
        motion[o + 2] = pz + (l * dz) / n;
      } else {
        motion[o] = px;
        motion[o + 1] = py;
        motion[o + 2] = pz + l;
      }
    }
  }
}

/** The rigid projection of B motions [B][frames][C], row b with the lengths (and keep mask) of problem floor(b / K). */
export function projectRigidRows(motion: Float64Array, B: number, K: number, frames: number, parents: ArrayLike<number>, lengths: ArrayLike<number>[], keep?: (ArrayLike<number> | undefined)[]): void {
  const C = 3 * (parents.length - 1);
  for (let b = 0; b < B; b++) projectRigid(motion, b * frames * C, frames, parents, lengths[Math.floor(b / K)], keep?.[Math.floor(b / K)]);
}

/**
 * The x0 estimates [B][L][C] projected in pose space, back as spectra (DCT-truncated), in place:
 * poses = D^-1[:, :L] y, projected, then y = D[:L] poses.
 */
export function projectRigidSpectra(dct: Dct, y: Float64Array, C: number, B: number, K: number, parents: ArrayLike<number>, lengths: ArrayLike<number>[]): void {
  const { N, L, inv, fwd } = dct;
  const pose = new Float64Array(N * C);
  for (let b = 0; b < B; b++) {
    const so = b * L * C;
    pose.fill(0);
    for (let i = 0; i < N; i++) {
      for (let k = 0; k < L; k++) {
        const w = inv[i * L + k];
        if (w === 0) continue;
        const yo = so + k * C, po = i * C;
        for (let c = 0; c < C; c++) pose[po + c] += w * y[yo + c];
      }
    }
    projectRigid(pose, 0, N, parents, lengths[Math.floor(b / K)]);
    for (let k = 0; k < L; k++) {
      const yo = so + k * C;
      for (let c = 0; c < C; c++) y[yo + c] = 0;
      for (let i = 0; i < N; i++) {
        const w = fwd[k * N + i], po = i * C;
        for (let c = 0; c < C; c++) y[yo + c] += w * pose[po + c];
      }
    }
  }
}

/**
 * Relative bone-length deviations |l - l_obs| / l_obs of `frames` poses [frames][C] at `offset`
 * against `lengths` [J], frame-major ([frames][J - 1]); bones of observed length 0 give NaN.
 */
export function boneDeviations(motion: ArrayLike<number>, offset: number, frames: number, parents: ArrayLike<number>, lengths: ArrayLike<number>): Float64Array {
  const J = parents.length, C = 3 * (J - 1);
  const out = new Float64Array(frames * (J - 1));
  for (let f = 0; f < frames; f++) {
    const b = offset + f * C;
    for (let j = 1; j < J; j++) {
      const p = parents[j];
      const dx = at(motion, b, j, 0) - at(motion, b, p, 0), dy = at(motion, b, j, 1) - at(motion, b, p, 1), dz = at(motion, b, j, 2) - at(motion, b, p, 2);
      const r = lengths[j];
      out[f * (J - 1) + j - 1] = r > 0 ? Math.abs(Math.sqrt(dx * dx + dy * dy + dz * dz) - r) / r : NaN;
    }
  }
  return out;
}
