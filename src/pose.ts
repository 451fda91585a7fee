/**
 * Between world positions [T][J][3] (root first, metres, z up) and the model's
 * space [T][C]: root-relative, root dropped, C = 3 (J - 1), laid out 3*joint + xyz.
 */

export function toModelSpace(pos: ArrayLike<number>, frames: number, J: number, start = 0): Float64Array {
  const C = 3 * (J - 1);
  const out = new Float64Array(frames * C);
  for (let f = 0; f < frames; f++) {
    const o = (start + f) * J * 3;
    for (let j = 1; j < J; j++) for (let d = 0; d < 3; d++) out[f * C + 3 * (j - 1) + d] = pos[o + 3 * j + d] - pos[o + d];
  }
  return out;
}

/** Model space [T][C] back to world positions with the root held at `root`. */
export function fromModelSpace(x: ArrayLike<number>, frames: number, J: number, root: ArrayLike<number>, offset = 0): Float32Array {
  const C = 3 * (J - 1);
  const out = new Float32Array(frames * J * 3);
  for (let f = 0; f < frames; f++) {
    const o = f * J * 3;
    for (let d = 0; d < 3; d++) out[o + d] = root[d];
    for (let j = 1; j < J; j++) for (let d = 0; d < 3; d++) out[o + 3 * j + d] = root[d] + x[offset + f * C + 3 * (j - 1) + d];
  }
  return out;
}

/** Root position of frame f. */
export function rootAt(pos: ArrayLike<number>, f: number, J: number): [number, number, number] {
  const o = f * J * 3;
  return [pos[o], pos[o + 1], pos[o + 2]];
}
