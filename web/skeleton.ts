/**
 * Pure skeleton helpers for the app (no DOM, no three.js): joint sides, a rest
 * pose built from the manifest's bone lengths, bone-length-preserving pose
 * edits, mirroring and the ADE/FDE of a prediction.
 * Positions are flat [frames][J][3] (metres, z up).
 */
import type { Skeleton } from '../src/manifest';

export type Side = 'left' | 'right' | 'centre';

/** Side of a joint from its name: LHip, LeftArm, l_hip, hip.L ... */
export function jointSide(name: string): Side {
  if (/^left/i.test(name) || /^L(?=[A-Z_\-\s.])/.test(name) || /^l[_\-\s.]/.test(name) || /[_\-\s.](l|left)$/i.test(name)) return 'left';
  if (/^right/i.test(name) || /^R(?=[A-Z_\-\s.])/.test(name) || /^r[_\-\s.]/.test(name) || /[_\-\s.](r|right)$/i.test(name)) return 'right';
  return 'centre';
}

/** The name without its side marker, lower case: "LHip" -> "hip". */
export function baseName(name: string): string {
  return name
    .replace(/^(left|right)/i, '')
    .replace(/^[LR](?=[A-Z_\-\s.])/, '')
    .replace(/^[lr][_\-\s.]/, '')
    .replace(/[_\-\s.](l|r|left|right)$/i, '')
    .replace(/^[_\-\s.]+/, '')
    .toLowerCase();
}

/** For each joint, its left/right counterpart (itself for centre joints). */
export function mirrorPairs(joints: string[]): number[] {
  const sides = joints.map(jointSide);
  const bases = joints.map(baseName);
  return joints.map((_, i) => {
    if (sides[i] === 'centre') return i;
    const other = sides[i] === 'left' ? 'right' : 'left';
    const j = bases.findIndex((b, k) => b === bases[i] && sides[k] === other);
    return j >= 0 ? j : i;
  });
}

/** Joint i and all its descendants. */
export function subtree(parents: number[], i: number): number[] {
  const out = [i];
  for (let j = i + 1; j < parents.length; j++) if (out.includes(parents[j])) out.push(j);
  return out;
}

type V3 = [number, number, number];

function norm(v: V3): V3 {
  const l = Math.hypot(v[0], v[1], v[2]) || 1;
  return [v[0] / l, v[1] / l, v[2] / l];
}

/** Direction of a joint from its parent in a standing rest pose (left = +x, facing -y, z up). */
function restDirection(name: string, parentName: string | null, parentDir: V3 | null): V3 {
  const side = jointSide(name);
  const s = side === 'left' ? 1 : side === 'right' ? -1 : 0;
  const b = baseName(name);
  const pb = parentName ? baseName(parentName) : '';
  if (/toe/.test(b)) return [0, -1, 0];
  if (/knee|shin|calf|ankle|foot|(^|[^p])leg/.test(b) && !/upleg/.test(b)) return [0, 0, -1];
  if (/hip|upleg|thigh|pelvis/.test(b) && s !== 0) return /upleg|thigh/.test(b) && /hip/.test(pb) ? [0, 0, -1] : [s, 0, 0];
  if (/shoulder|clavicle|collar/.test(b)) return s ? [s, 0, 0.05] : [0, 0, 1];
  if (/elbow|arm/.test(b) && !/forearm/.test(b)) return s ? norm([0.18 * s, 0, -1]) : [0, 0, -1];
  if (/wrist|hand|forearm|finger|thumb/.test(b)) return s ? norm([0.1 * s, -0.12, -1]) : [0, 0, -1];
  if (/spine|thorax|chest|neck|head|torso|back|nose|jaw|site/.test(b)) return [0, 0, 1];
  if (s !== 0 && !parentDir) return [s, 0, 0];
  return parentDir ?? [0, 0, 1];
}

/** One standing frame [J][3] with the given bone lengths; feet on z = 0, root above the origin. */
export function restPose(sk: Skeleton, boneLengths?: number[]): Float32Array {
  const J = sk.joints.length;
  const pos = new Float32Array(J * 3);
  const dirs: V3[] = [];
  for (let j = 0; j < J; j++) {
    const p = sk.parents[j];
    if (p < 0) {
      dirs.push([0, 0, 1]);
      continue;
    }
    const d = restDirection(sk.joints[j], sk.joints[p] ?? null, p > 0 ? dirs[p] : null);
    dirs.push(d);
    const len = boneLengths?.[j] ?? 0.2;
    for (let k = 0; k < 3; k++) pos[j * 3 + k] = pos[p * 3 + k] + d[k] * len;
  }
  let minZ = Infinity;
  for (let j = 0; j < J; j++) minZ = Math.min(minZ, pos[j * 3 + 2]);
  for (let j = 0; j < J; j++) pos[j * 3 + 2] -= minZ;
  return pos;
}

/** Repeat one frame [J][3] `frames` times. */
export function repeatFrame(frame: ArrayLike<number>, frames: number): Float32Array {
  const n = frame.length;
  const out = new Float32Array(n * frames);
  for (let f = 0; f < frames; f++) for (let i = 0; i < n; i++) out[f * n + i] = frame[i];
  return out;
}

/** Rotate joint i's subtree about its parent so that joint i points at `target` (bone lengths kept). In place. */
export function rotateSubtree(pose: Float32Array, parents: number[], i: number, target: ArrayLike<number>): void {
  const p = parents[i];
  if (p < 0) return;
  const o: V3 = [pose[p * 3], pose[p * 3 + 1], pose[p * 3 + 2]];
  const a = norm([pose[i * 3] - o[0], pose[i * 3 + 1] - o[1], pose[i * 3 + 2] - o[2]]);
  const t: V3 = [target[0] - o[0], target[1] - o[1], target[2] - o[2]];
  if (Math.hypot(t[0], t[1], t[2]) < 1e-9) return;
  const b = norm(t);
  // Rodrigues: axis a x b, angle between them
  let axis: V3 = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const sin = Math.hypot(axis[0], axis[1], axis[2]);
  const cos = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  if (sin < 1e-9) {
    if (cos > 0) return;
    // opposite: any axis perpendicular to a
    axis = norm(Math.abs(a[0]) < 0.9 ? [0, -a[2], a[1]] : [-a[2], 0, a[0]]);
  } else axis = [axis[0] / sin, axis[1] / sin, axis[2] / sin];
  const ang = Math.atan2(sin, cos);
  const c = Math.cos(ang), s = Math.sin(ang), k = 1 - c;
  const [x, y, z] = axis;
  const R = [c + x * x * k, x * y * k - z * s, x * z * k + y * s, y * x * k + z * s, c + y * y * k, y * z * k - x * s, z * x * k - y * s, z * y * k + x * s, c + z * z * k];
  for (const j of subtree(parents, i)) {
    const v = [pose[j * 3] - o[0], pose[j * 3 + 1] - o[1], pose[j * 3 + 2] - o[2]];
    for (let r = 0; r < 3; r++) pose[j * 3 + r] = o[r] + R[r * 3] * v[0] + R[r * 3 + 1] * v[1] + R[r * 3 + 2] * v[2];
  }
}

/** Mirror a pose left/right about the body's sagittal plane through the root (a new array). */
export function mirrorPose(pose: ArrayLike<number>, joints: string[]): Float32Array {
  const J = joints.length;
  const sides = joints.map(jointSide);
  const pairs = mirrorPairs(joints);
  const mean = (side: Side): V3 => {
    const m: V3 = [0, 0, 0];
    let n = 0;
    for (let j = 0; j < J; j++) if (sides[j] === side) { for (let k = 0; k < 3; k++) m[k] += pose[j * 3 + k]; n++; }
    return n ? [m[0] / n, m[1] / n, m[2] / n] : m;
  };
  const l = mean('left'), r = mean('right');
  let n: V3 = [l[0] - r[0], l[1] - r[1], 0];
  if (Math.hypot(n[0], n[1]) < 1e-6) n = [1, 0, 0];
  n = norm(n);
  const root: V3 = [pose[0], pose[1], pose[2]];
  const refl = new Float32Array(J * 3);
  for (let j = 0; j < J; j++) {
    const v = [pose[j * 3] - root[0], pose[j * 3 + 1] - root[1], pose[j * 3 + 2] - root[2]];
    const d = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    for (let k = 0; k < 3; k++) refl[j * 3 + k] = root[k] + v[k] - 2 * d * n[k];
  }
  const out = new Float32Array(J * 3);
  for (let j = 0; j < J; j++) for (let k = 0; k < 3; k++) out[j * 3 + k] = refl[pairs[j] * 3 + k];
  return out;
}

export interface Errors {
  ade: number;
  fde: number;
  /** Per sample, mean over frames of the pose-vector L2 distance. */
  perSample: number[];
  best: number;
  /** Frames of real continuation they were measured over (FDE: at the last of them). */
  frames: number;
}

/**
 * ADE/FDE of K samples against the ground truth (the paper's protocol): distances
 * are the L2 norm over the whole root-relative pose vector of a frame; ADE is the
 * min over samples of the mean over the predicted frames, FDE the min at the last.
 * `motion` [K][N][C] model space; `gt` [F][C] for frames H..N-1.
 */
export function predictionErrors(motion: ArrayLike<number>, K: number, N: number, C: number, H: number, gt: ArrayLike<number>, frames = N - H): Errors {
  const F = Math.min(frames, N - H);
  const perSample: number[] = [];
  let fde = Infinity;
  for (let k = 0; k < K; k++) {
    let sum = 0;
    let last = 0;
    for (let f = 0; f < F; f++) {
      let s = 0;
      const o = (k * N + H + f) * C;
      for (let c = 0; c < C; c++) {
        const d = motion[o + c] - gt[f * C + c];
        s += d * d;
      }
      const dist = Math.sqrt(s);
      sum += dist;
      if (f === F - 1) last = dist;
    }
    perSample.push(sum / F);
    fde = Math.min(fde, last);
  }
  let best = 0;
  perSample.forEach((v, k) => { if (v < perSample[best]) best = k; });
  return { ade: perSample[best], fde, perSample, best, frames: F };
}

/** Mean per-joint distance (metres) between frames of two model-space motions, over the given channels' joints. */
export function meanJointDistance(a: ArrayLike<number>, aOff: number, b: ArrayLike<number>, bOff: number, frames: number, C: number, joints?: number[]): number {
  const js = joints ?? Array.from({ length: C / 3 }, (_, j) => j);
  let sum = 0;
  for (let f = 0; f < frames; f++) {
    for (const j of js) {
      const o = f * C + 3 * j;
      sum += Math.hypot(a[aOff + o] - b[bOff + o], a[aOff + o + 1] - b[bOff + o + 1], a[aOff + o + 2] - b[bOff + o + 2]);
    }
  }
  return sum / (frames * js.length);
}
