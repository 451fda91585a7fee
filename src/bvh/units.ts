/**
 * Units and axes. A file's frame is mapped to the model's (metres, z up) by
 * model = scale * A * file, where A is a proper rotation (det +1, so left stays
 * left) taking the file's up axis to +z: for y up, (x, y, z) -> (x, -z, y).
 */
import type { Mat3 } from './math';

export type UpAxis = 'x' | 'y' | 'z' | '-x' | '-y' | '-z';
/** 'cmu' is the CMU/ASF length unit, 1/0.45 inch = 5.644 cm, used by the CMU BVH conversions. */
export type UnitName = 'm' | 'cm' | 'mm' | 'in' | 'cmu';

/** Metres per unit. */
export const UNIT_SCALES: Readonly<Record<UnitName, number>> = { m: 1, cm: 0.01, mm: 0.001, in: 0.0254, cmu: 0.0254 / 0.45 };

export const UP_AXES: readonly UpAxis[] = ['x', 'y', 'z', '-x', '-y', '-z'];

/** Rotation A (row-major) with A * up = +z: rows are new x, new y = z' x x', new z = up. */
export function axisMapForUp(up: UpAxis): Mat3 {
  const sign = up.startsWith('-') ? -1 : 1;
  const k = 'xyz'.indexOf(up[up.length - 1]);
  const z = [0, 0, 0];
  z[k] = sign;
  const x = [0, 0, 0];
  x[k === 0 ? 1 : 0] = 1;
  const y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]];
  return Float64Array.of(...x, ...y, ...z);
}
