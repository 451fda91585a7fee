/**
 * The CLI's JSON motion format: {"fps": n, "joints": [names], "frames": [[[x,y,z], ...], ...]},
 * metres, z up, the model's skeleton with the root. Parsing validates untrusted input.
 */

export interface PositionsClip {
  fps: number;
  joints: string[];
  frames: number;
  /** [frame][joint][xyz] */
  data: Float32Array;
}

export class MotionJsonError extends Error {
  constructor(message: string) {
    super(message);
    this.name = 'MotionJsonError';
  }
}

export function parseMotionJson(text: string, expectJoints: string[], source = 'input'): PositionsClip {
  let raw: unknown;
  try {
    raw = JSON.parse(text);
  } catch (e) {
    throw new MotionJsonError(`${source}: not valid JSON (${(e as Error).message})`);
  }
  if (typeof raw !== 'object' || raw === null) throw new MotionJsonError(`${source}: expected an object with fps, joints, frames`);
  const o = raw as Record<string, unknown>;
  if (typeof o.fps !== 'number' || !(o.fps > 0) || o.fps > 1000) throw new MotionJsonError(`${source}: "fps" must be a positive number`);
  if (!Array.isArray(o.joints) || !o.joints.every((j) => typeof j === 'string')) throw new MotionJsonError(`${source}: "joints" must be a list of names`);
  const joints = o.joints as string[];
  if (joints.length !== expectJoints.length || joints.some((j, i) => j !== expectJoints[i])) {
    const missing = expectJoints.filter((j) => !joints.includes(j));
    throw new MotionJsonError(`${source}: "joints" must be the model's skeleton (${expectJoints.join(', ')})${missing.length ? `; missing ${missing.join(', ')}` : '; same names, same order'}`);
  }
  if (!Array.isArray(o.frames) || o.frames.length === 0) throw new MotionJsonError(`${source}: "frames" must be a non-empty list`);
  const J = joints.length;
  const frames = o.frames as unknown[];
  const data = new Float32Array(frames.length * J * 3);
  frames.forEach((f, fi) => {
    if (!Array.isArray(f) || f.length !== J) throw new MotionJsonError(`${source}: frame ${fi} must have ${J} joints`);
    f.forEach((p, j) => {
      if (!Array.isArray(p) || p.length !== 3 || !p.every((v) => typeof v === 'number' && Number.isFinite(v))) {
        throw new MotionJsonError(`${source}: frame ${fi}, joint ${joints[j]} must be [x, y, z] numbers`);
      }
      data.set(p as number[], (fi * J + j) * 3);
    });
  });
  return { fps: o.fps, joints, frames: frames.length, data };
}

/** Linear resampling of positions to another frame rate. */
export function resampleClip(c: PositionsClip, fps: number): PositionsClip {
  if (Math.abs(c.fps - fps) < 1e-9) return c;
  const J = c.joints.length;
  const dur = (c.frames - 1) / c.fps;
  const n = Math.max(1, Math.floor(dur * fps + 1e-9) + 1);
  const out = new Float32Array(n * J * 3);
  for (let i = 0; i < n; i++) {
    const s = (i / fps) * c.fps;
    const a = Math.min(Math.floor(s), c.frames - 1);
    const b = Math.min(a + 1, c.frames - 1);
    const w = s - a;
    for (let k = 0; k < J * 3; k++) out[i * J * 3 + k] = c.data[a * J * 3 + k] * (1 - w) + c.data[b * J * 3 + k] * w;
  }
  return { fps, joints: c.joints, frames: n, data: out };
}

export function nested(data: ArrayLike<number>, frames: number, J: number, offset = 0, digits = 5): number[][][] {
  const r = (v: number) => Number(v.toFixed(digits));
  return Array.from({ length: frames }, (_, f) => Array.from({ length: J }, (_, j) => {
    const o = offset + (f * J + j) * 3;
    return [r(data[o]), r(data[o + 1]), r(data[o + 2])];
  }));
}
