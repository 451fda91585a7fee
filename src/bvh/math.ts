/**
 * 3-D helpers for the BVH module. Matrices are row-major 3x3 Float64Arrays that
 * act on column vectors (v' = M v); rotations are right-handed, as in BVH and
 * three.js. Euler angles follow the BVH convention: channels listed
 * "Zrotation Yrotation Xrotation" give R = Rz * Ry * Rx. Also: the minimal
 * (swing) rotation between two directions and the best-fit rotation of several
 * vector pairs (Horn's quaternion method).
 */

export type Mat3 = Float64Array;
export type Vec3 = [number, number, number];
export type Axis = 0 | 1 | 2;
/** Rotation channel order, first letter = first channel listed = leftmost factor. */
export type EulerOrder = 'XYZ' | 'XZY' | 'YXZ' | 'YZX' | 'ZXY' | 'ZYX';

export const DEG = Math.PI / 180;
export const EULER_ORDERS: readonly EulerOrder[] = ['XYZ', 'XZY', 'YXZ', 'YZX', 'ZXY', 'ZYX'];

export function identity(): Mat3 {
  return Float64Array.of(1, 0, 0, 0, 1, 0, 0, 0, 1);
}

/** In place: R <- R * R_axis(rad). The one routine that composes BVH rotation channels. */
export function rotateAbout(r: Mat3, axis: Axis, rad: number): void {
  const c = Math.cos(rad), s = Math.sin(rad);
  const i = (axis + 1) % 3, j = (axis + 2) % 3;
  for (let row = 0; row < 3; row++) {
    const a = r[row * 3 + i], b = r[row * 3 + j];
    r[row * 3 + i] = c * a + s * b;
    r[row * 3 + j] = c * b - s * a;
  }
}

/** a * b (out may alias neither). */
export function mul(a: Mat3, b: Mat3, out: Mat3 = new Float64Array(9)): Mat3 {
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) out[i * 3 + j] = a[i * 3] * b[j] + a[i * 3 + 1] * b[3 + j] + a[i * 3 + 2] * b[6 + j];
  }
  return out;
}

/** a^T * b (out may alias neither). */
export function mulTransposed(a: Mat3, b: Mat3, out: Mat3 = new Float64Array(9)): Mat3 {
  for (let i = 0; i < 3; i++) {
    for (let j = 0; j < 3; j++) out[i * 3 + j] = a[i] * b[j] + a[3 + i] * b[3 + j] + a[6 + i] * b[6 + j];
  }
  return out;
}

/** m * v */
export function apply(m: Mat3, v: ArrayLike<number>): Vec3 {
  return [
    m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
    m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
    m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
  ];
}

/** m^T * v */
export function applyTransposed(m: Mat3, v: ArrayLike<number>): Vec3 {
  return [
    m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
    m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
    m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
  ];
}

export function det3(m: ArrayLike<number>): number {
  return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
}

export function norm(v: ArrayLike<number>): number {
  return Math.hypot(v[0], v[1], v[2]);
}

export function cross(a: ArrayLike<number>, b: ArrayLike<number>): Vec3 {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

export function dot(a: ArrayLike<number>, b: ArrayLike<number>): number {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

function axisOf(letter: string): Axis {
  return letter === 'X' ? 0 : letter === 'Y' ? 1 : 2;
}

/** R = R_order[0](a0) R_order[1](a1) R_order[2](a2), angles in degrees. */
export function eulerToMatrix(order: EulerOrder, deg: ArrayLike<number>): Mat3 {
  const r = identity();
  for (let k = 0; k < 3; k++) rotateAbout(r, axisOf(order[k]), deg[k] * DEG);
  return r;
}

/**
 * Angles in degrees [a0, a1, a2] with eulerToMatrix(order, angles) = m
 * (m a rotation). Middle angle in [-90, 90]; at gimbal lock the last angle is 0.
 */
export function matrixToEuler(m: Mat3, order: EulerOrder): Vec3 {
  const i = axisOf(order[0]), j = axisOf(order[1]), k = axisOf(order[2]);
  // parity +1 for cyclic orders (XYZ, YZX, ZXY), -1 otherwise
  const s = (j - i + 3) % 3 === 1 ? 1 : -1;
  const at = (r: number, c: number): number => m[r * 3 + c];
  const cb = Math.hypot(at(i, i), at(i, j));
  const b = Math.atan2(s * at(i, k), cb);
  let a: number, c: number;
  if (cb > 1e-12) {
    a = Math.atan2(-s * at(j, k), at(k, k));
    c = Math.atan2(-s * at(i, j), at(i, i));
  } else {
    a = Math.atan2(s * at(k, j), at(j, j));
    c = 0;
  }
  return [a / DEG, b / DEG, c / DEG];
}

/** Rotation of `rad` about the unit axis n (Rodrigues). */
export function axisAngle(n: ArrayLike<number>, rad: number): Mat3 {
  const c = Math.cos(rad), s = Math.sin(rad), t = 1 - c;
  const [x, y, z] = [n[0], n[1], n[2]];
  return Float64Array.of(
    t * x * x + c, t * x * y - s * z, t * x * z + s * y,
    t * x * y + s * z, t * y * y + c, t * y * z - s * x,
    t * x * z - s * y, t * y * z + s * x, t * z * z + c,
  );
}

/** Minimal rotation taking direction u to direction v (identity if either is ~0). */
export function swing(u: ArrayLike<number>, v: ArrayLike<number>): Mat3 {
  const nu = norm(u), nv = norm(v);
  if (nu < 1e-12 || nv < 1e-12) return identity();
  const a: Vec3 = [u[0] / nu, u[1] / nu, u[2] / nu];
  const b: Vec3 = [v[0] / nv, v[1] / nv, v[2] / nv];
  const ax = cross(a, b);
  const sn = norm(ax), cs = dot(a, b);
  if (sn > 1e-12) return axisAngle([ax[0] / sn, ax[1] / sn, ax[2] / sn], Math.atan2(sn, cs));
  if (cs > 0) return identity();
  // opposite: half turn about any axis perpendicular to a
  const helper: Vec3 = Math.abs(a[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
  const p = cross(a, helper);
  const np = norm(p);
  return axisAngle([p[0] / np, p[1] / np, p[2] / np], Math.PI);
}

function quatToMatrix(w: number, x: number, y: number, z: number): Mat3 {
  const n = Math.hypot(w, x, y, z) || 1;
  w /= n; x /= n; y /= n; z /= n;
  return Float64Array.of(
    1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
    2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
    2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
  );
}

/** Eigenvector of the largest eigenvalue of a symmetric 4x4 matrix (cyclic Jacobi). */
function maxEigenvector4(input: ArrayLike<number>): [number, number, number, number] {
  const a = Float64Array.from(input);
  const v = Float64Array.of(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1);
  for (let sweep = 0; sweep < 60; sweep++) {
    let off = 0;
    for (let p = 0; p < 4; p++) for (let q = p + 1; q < 4; q++) off += a[p * 4 + q] ** 2;
    if (off < 1e-30) break;
    for (let p = 0; p < 4; p++) {
      for (let q = p + 1; q < 4; q++) {
        const apq = a[p * 4 + q];
        if (Math.abs(apq) < 1e-300) continue;
        const theta = (a[q * 4 + q] - a[p * 4 + p]) / (2 * apq);
        const t = (theta >= 0 ? 1 : -1) / (Math.abs(theta) + Math.sqrt(theta * theta + 1));
        const c = 1 / Math.sqrt(t * t + 1), s = t * c;
        for (let k = 0; k < 4; k++) {
          const akp = a[k * 4 + p], akq = a[k * 4 + q];
          a[k * 4 + p] = c * akp - s * akq;
          a[k * 4 + q] = s * akp + c * akq;
        }
        for (let k = 0; k < 4; k++) {
          const apk = a[p * 4 + k], aqk = a[q * 4 + k];
          a[p * 4 + k] = c * apk - s * aqk;
          a[q * 4 + k] = s * apk + c * aqk;
        }
        for (let k = 0; k < 4; k++) {
          const vkp = v[k * 4 + p], vkq = v[k * 4 + q];
          v[k * 4 + p] = c * vkp - s * vkq;
          v[k * 4 + q] = s * vkp + c * vkq;
        }
      }
    }
  }
  let best = 0;
  for (let i = 1; i < 4; i++) if (a[i * 5] > a[best * 5]) best = i;
  return [v[best], v[4 + best], v[8 + best], v[12 + best]];
}

/**
 * Rotation R that best maps the directions `from[i]` onto `to[i]`
 * (maximises sum to_i . R from_i over unit vectors; Horn 1987).
 * Pairs with a zero vector are ignored; one usable pair gives the swing.
 */
export function fitRotation(from: ArrayLike<number>[], to: ArrayLike<number>[]): Mat3 {
  const pairs: [Vec3, Vec3][] = [];
  for (let i = 0; i < from.length; i++) {
    const na = norm(from[i]), nb = norm(to[i]);
    if (na < 1e-12 || nb < 1e-12) continue;
    pairs.push([
      [from[i][0] / na, from[i][1] / na, from[i][2] / na],
      [to[i][0] / nb, to[i][1] / nb, to[i][2] / nb],
    ]);
  }
  if (pairs.length === 0) return identity();
  if (pairs.length === 1) return swing(pairs[0][0], pairs[0][1]);
  const S = new Float64Array(9); // S[a][b] = sum from_a to_b
  for (const [a, b] of pairs) for (let r = 0; r < 3; r++) for (let c = 0; c < 3; c++) S[r * 3 + c] += a[r] * b[c];
  const [xx, xy, xz, yx, yy, yz, zx, zy, zz] = S;
  const [w, x, y, z] = maxEigenvector4([
    xx + yy + zz, yz - zy, zx - xz, xy - yx,
    yz - zy, xx - yy - zz, xy + yx, zx + xz,
    zx - xz, xy + yx, -xx + yy - zz, yz + zy,
    xy - yx, zx + xz, yz + zy, -xx - yy + zz,
  ]);
  return quatToMatrix(w, x, y, z);
}
