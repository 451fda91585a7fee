/**
 * Forward kinematics of a parsed BVH: world positions of every joint (End Sites
 * included) for every frame, in the file's own units and axes.
 *
 * Per joint: local = translate(OFFSET + position channels) * R, where R is the
 * product of the rotation channels in the order listed (channels
 * "Zrotation Yrotation Xrotation" give R = Rz * Ry * Rx, angles in degrees);
 * world = parent world * local. This is the convention of three.js's
 * BVHLoader (position channels add to the OFFSET, on any joint).
 */
import { DEG, identity, mul, rotateAbout, type Axis, type Mat3 } from './math';
import type { BvhFile, BvhJoint } from './parse';

export interface FkResult {
  /** Joint names in file order; End Sites are "<parent>_end". */
  names: string[];
  /** Parent index of each joint, -1 for a root. */
  parents: number[];
  fps: number;
  frames: number;
  /** frames * joints * 3, [frame][joint][xyz], file units and axes. */
  positions: Float32Array;
  /** joints * 3: the rest pose (every channel 0, i.e. the OFFSETs). */
  rest: Float32Array;
}

/** Channel codes: 0..2 position x/y/z, 3..5 rotation about x/y/z. */
function channelCodes(j: BvhJoint): Uint8Array {
  return Uint8Array.from(j.channels, (c) => (c.charCodeAt(0) - 88) + (c.endsWith('rotation') ? 3 : 0));
}

/** Local translation and rotation of joint j for one motion row (null row = rest). */
export function localTransform(j: BvhJoint, codes: Uint8Array, row: Float64Array | null, rowStart: number, t: Float64Array, r: Mat3): void {
  t[0] = j.offset[0];
  t[1] = j.offset[1];
  t[2] = j.offset[2];
  r.set(IDENTITY);
  if (!row) return;
  for (let k = 0; k < codes.length; k++) {
    const v = row[rowStart + j.channelStart + k];
    const code = codes[k];
    if (code < 3) t[code] += v;
    else rotateAbout(r, (code - 3) as Axis, v * DEG);
  }
}

const IDENTITY = identity();

function poseInto(bvh: BvhFile, codes: Uint8Array[], row: Float64Array | null, rowStart: number, out: Float32Array, outStart: number, worldR: Float64Array, worldP: Float64Array): void {
  const t = new Float64Array(3), r: Mat3 = new Float64Array(9), tmp: Mat3 = new Float64Array(9);
  bvh.joints.forEach((j, i) => {
    localTransform(j, codes[i], row, rowStart, t, r);
    const p = j.parent;
    if (p < 0) {
      worldR.set(r, i * 9);
      worldP.set(t, i * 3);
    } else {
      const pr = worldR.subarray(p * 9, p * 9 + 9);
      mul(pr, r, tmp);
      worldR.set(tmp, i * 9);
      for (let a = 0; a < 3; a++) {
        worldP[i * 3 + a] = worldP[p * 3 + a] + pr[a * 3] * t[0] + pr[a * 3 + 1] * t[1] + pr[a * 3 + 2] * t[2];
      }
    }
    out[outStart + i * 3] = worldP[i * 3];
    out[outStart + i * 3 + 1] = worldP[i * 3 + 1];
    out[outStart + i * 3 + 2] = worldP[i * 3 + 2];
  });
}

/** World positions of every joint for every frame (and the rest pose). */
export function forwardKinematics(bvh: BvhFile): FkResult {
  const J = bvh.joints.length;
  const codes = bvh.joints.map(channelCodes);
  const worldR = new Float64Array(J * 9), worldP = new Float64Array(J * 3);
  const positions = new Float32Array(bvh.frames * J * 3);
  for (let f = 0; f < bvh.frames; f++) poseInto(bvh, codes, bvh.motion, f * bvh.channelCount, positions, f * J * 3, worldR, worldP);
  const rest = new Float32Array(J * 3);
  poseInto(bvh, codes, null, 0, rest, 0, worldR, worldP);
  return {
    names: bvh.joints.map((j) => j.name),
    parents: bvh.joints.map((j) => j.parent),
    fps: bvh.fps,
    frames: bvh.frames,
    positions,
    rest,
  };
}
