/**
 * Motion: joint positions over time, the exchange type of the app.
 * `data` is laid out [frame][joint][xyz] (root included), metres, z up in the
 * model's frame. Small helpers: create/validate, get/set a joint, slice frames,
 * and resample to another frame rate by linear interpolation.
 */

export interface Motion {
  /** Frames per second. */
  fps: number;
  /** Joints per frame (root included). */
  joints: number;
  /** Number of frames. */
  frames: number;
  /** frames * joints * 3 values, [frame][joint][xyz]. */
  data: Float32Array;
}

export type Vec3Tuple = [number, number, number];

/** Throws a RangeError when the fields of `m` are inconsistent. */
export function checkMotion(m: Motion): void {
  if (!Number.isInteger(m.frames) || m.frames < 0) throw new RangeError(`motion frames must be a non-negative integer, got ${m.frames}`);
  if (!Number.isInteger(m.joints) || m.joints < 1) throw new RangeError(`motion joints must be a positive integer, got ${m.joints}`);
  if (!(m.fps > 0) || !Number.isFinite(m.fps)) throw new RangeError(`motion fps must be a positive number, got ${m.fps}`);
  const n = m.frames * m.joints * 3;
  if (m.data.length !== n) throw new RangeError(`motion data has ${m.data.length} values, expected frames*joints*3 = ${n}`);
}

/** A motion of `frames` x `joints` (zeros unless `data` is given). */
export function createMotion(frames: number, joints: number, fps: number, data?: Float32Array): Motion {
  const m: Motion = { fps, joints, frames, data: data ?? new Float32Array(Math.max(0, frames * joints * 3)) };
  checkMotion(m);
  return m;
}

function index(m: Motion, frame: number, joint: number): number {
  if (!(frame >= 0 && frame < m.frames && Number.isInteger(frame))) throw new RangeError(`frame ${frame} out of range 0..${m.frames - 1}`);
  if (!(joint >= 0 && joint < m.joints && Number.isInteger(joint))) throw new RangeError(`joint ${joint} out of range 0..${m.joints - 1}`);
  return (frame * m.joints + joint) * 3;
}

/** Position of one joint in one frame. */
export function getJoint(m: Motion, frame: number, joint: number): Vec3Tuple {
  const i = index(m, frame, joint);
  return [m.data[i], m.data[i + 1], m.data[i + 2]];
}

/** Sets the position of one joint in one frame. */
export function setJoint(m: Motion, frame: number, joint: number, xyz: ArrayLike<number>): void {
  const i = index(m, frame, joint);
  m.data[i] = xyz[0];
  m.data[i + 1] = xyz[1];
  m.data[i + 2] = xyz[2];
}

/** Frames [start, end) as a new motion (a copy); the range is clamped to the motion. */
export function sliceFrames(m: Motion, start: number, end = m.frames): Motion {
  const s = Math.max(0, Math.min(m.frames, Math.floor(start)));
  const e = Math.max(s, Math.min(m.frames, Math.floor(end)));
  const stride = m.joints * 3;
  return { fps: m.fps, joints: m.joints, frames: e - s, data: m.data.slice(s * stride, e * stride) };
}

/** Number of frames when resampling `frames` frames from `fromFps` to `toFps` (same start, no extrapolation). */
export function resampledFrameCount(frames: number, fromFps: number, toFps: number): number {
  if (frames <= 0) return 0;
  return Math.floor(((frames - 1) * toFps) / fromFps + 1e-9) + 1;
}

/**
 * Resamples to `fps` by linear interpolation between neighbouring frames.
 * Output frame k is at time k / fps; the last output frame is the last one
 * at or before the end of the input.
 */
export function resampleMotion(m: Motion, fps: number): Motion {
  checkMotion(m);
  if (!(fps > 0) || !Number.isFinite(fps)) throw new RangeError(`target fps must be a positive number, got ${fps}`);
  if (fps === m.fps) return { ...m, data: m.data.slice() };
  const n = resampledFrameCount(m.frames, m.fps, fps);
  const stride = m.joints * 3;
  const out = new Float32Array(n * stride);
  for (let k = 0; k < n; k++) {
    const u = (k * m.fps) / fps;
    const i0 = Math.min(m.frames - 1, Math.floor(u + 1e-9));
    const i1 = Math.min(m.frames - 1, i0 + 1);
    const w = Math.min(1, Math.max(0, u - i0));
    const a = i0 * stride, b = i1 * stride, o = k * stride;
    for (let c = 0; c < stride; c++) out[o + c] = m.data[a + c] * (1 - w) + m.data[b + c] * w;
  }
  return { fps, joints: m.joints, frames: n, data: out };
}
