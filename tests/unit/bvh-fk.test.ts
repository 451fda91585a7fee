/** forwardKinematics against hand-computed cases and three.js's BVHLoader; the rotation helpers. */
import { describe, expect, it } from 'vitest';
import { Vector3 } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { forwardKinematics } from '../../src/bvh/fk';
import { EULER_ORDERS, det3, eulerToMatrix, fitRotation, matrixToEuler, swing, apply, type Mat3, type Vec3 } from '../../src/bvh/math';
import { parseBvh } from '../../src/bvh/parse';
import { buildBvh, rng, type SpecJoint } from './bvh-synth';

const d2r = Math.PI / 180;
const Rx = (a: number): number[] => [1, 0, 0, 0, Math.cos(a * d2r), -Math.sin(a * d2r), 0, Math.sin(a * d2r), Math.cos(a * d2r)];
const Ry = (a: number): number[] => [Math.cos(a * d2r), 0, Math.sin(a * d2r), 0, 1, 0, -Math.sin(a * d2r), 0, Math.cos(a * d2r)];
const Rz = (a: number): number[] => [Math.cos(a * d2r), -Math.sin(a * d2r), 0, Math.sin(a * d2r), Math.cos(a * d2r), 0, 0, 0, 1];
const mm = (a: number[], b: number[]): number[] => [0, 1, 2].flatMap((i) => [0, 1, 2].map((j) => a[i * 3] * b[j] + a[i * 3 + 1] * b[3 + j] + a[i * 3 + 2] * b[6 + j]));
const mv = (a: number[], v: number[]): number[] => [0, 1, 2].map((i) => a[i * 3] * v[0] + a[i * 3 + 1] * v[1] + a[i * 3 + 2] * v[2]);

function pos(fk: ReturnType<typeof forwardKinematics>, f: number, j: number): number[] {
  const J = fk.names.length;
  return Array.from(fk.positions.slice((f * J + j) * 3, (f * J + j) * 3 + 3));
}

function expectClose(a: ArrayLike<number>, b: ArrayLike<number>, eps = 1e-5): void {
  expect(a.length).toBe(b.length);
  for (let i = 0; i < a.length; i++) expect(Math.abs(a[i] - b[i])).toBeLessThan(eps);
}

describe('forwardKinematics: hand-built cases', () => {
  it('root translation + Zrotation 90 moves the child', () => {
    const t = buildBvh(
      [
        { name: 'root', parent: -1, offset: [0, 0, 0], channels: ['Xposition', 'Yposition', 'Zposition', 'Zrotation'] },
        { name: 'child', parent: 0, offset: [1, 0, 0], channels: ['Xrotation'], end: [0, 2, 0] },
      ],
      [[1, 2, 3, 90, 0], [1, 2, 3, 90, 90]],
    );
    const fk = forwardKinematics(parseBvh(t));
    expect(fk.names).toEqual(['root', 'child', 'child_end']);
    expect(fk.parents).toEqual([-1, 0, 1]);
    expectClose(pos(fk, 0, 0), [1, 2, 3]);
    expectClose(pos(fk, 0, 1), [1, 3, 3]);
    expectClose(pos(fk, 0, 2), [-1, 3, 3]); // (0,2,0) turned by Rz(90) -> (-2,0,0)
    // frame 1: child Xrotation 90 turns the end's (0,2,0) to (0,0,2), then Rz(90) leaves z alone
    expectClose(pos(fk, 1, 2), [1, 3, 5]);
    expectClose(Array.from(fk.rest), [0, 0, 0, 1, 0, 0, 1, 2, 0]);
  });

  it('rotation channels compose in the order listed: Z Y X means Rz * Ry * Rx', () => {
    const end: Vec3 = [0.3, 1, -0.7];
    const mk = (ch: string[], vals: number[]): number[] => {
      const t = buildBvh([{ name: 'r', parent: -1, offset: [0, 0, 0], channels: ch, end }], [vals]);
      return pos(forwardKinematics(parseBvh(t)), 0, 1);
    };
    const [a, b, c] = [30, 45, 60];
    expectClose(mk(['Zrotation', 'Yrotation', 'Xrotation'], [a, b, c]), mv(mm(mm(Rz(a), Ry(b)), Rx(c)), end));
    expectClose(mk(['Xrotation', 'Yrotation', 'Zrotation'], [a, b, c]), mv(mm(mm(Rx(a), Ry(b)), Rz(c)), end));
    expectClose(mk(['Yrotation', 'Zrotation', 'Xrotation'], [a, b, c]), mv(mm(mm(Ry(a), Rz(b)), Rx(c)), end));
    // hand-computed: Rz(90) Rx(90) (0,1,0) = Rz(90) (0,0,1) = (0,0,1); Rx(90) Rz(90) (0,1,0) = Rx(90) (-1,0,0) = (-1,0,0)
    const t2 = (ch: string[]): number[] => pos(forwardKinematics(parseBvh(buildBvh([{ name: 'r', parent: -1, offset: [0, 0, 0], channels: ch, end: [0, 1, 0] }], [[90, 90]]))), 0, 1);
    expectClose(t2(['Zrotation', 'Xrotation']), [0, 0, 1]);
    expectClose(t2(['Xrotation', 'Zrotation']), [-1, 0, 0]);
  });

  it('position channels on a non-root joint add to its OFFSET, in the parent frame', () => {
    const t = buildBvh(
      [
        { name: 'r', parent: -1, offset: [10, 0, 0], channels: ['Yrotation'] },
        { name: 'c', parent: 0, offset: [1, 0, 0], channels: ['Xposition', 'Yposition', 'Zposition', 'Zrotation'], end: [1, 0, 0] },
      ],
      [[90, 0.5, 2, 0, 90]],
    );
    const fk = forwardKinematics(parseBvh(t));
    // root at its OFFSET; Ry(90) maps (1.5, 2, 0) to (0, 2, -1.5)
    expectClose(pos(fk, 0, 0), [10, 0, 0]);
    expectClose(pos(fk, 0, 1), [10, 2, -1.5]);
    // end: Ry(90) Rz(90) (1,0,0) = Ry(90) (0,1,0) = (0,1,0)
    expectClose(pos(fk, 0, 2), [10, 3, -1.5]);
  });
});

/** World positions of every non-End-Site bone per frame from three.js's BVHLoader. */
function threePositions(text: string): { names: string[]; frames: number[][][] } {
  const { skeleton, clip } = new BVHLoader().parse(text);
  const bones = skeleton.bones.filter((b) => b.name !== 'ENDSITE');
  const tracks = new Map(clip.tracks.map((t) => [t.name, t.values]));
  const n = clip.tracks[0].times.length;
  const frames: number[][][] = [];
  const v = new Vector3();
  for (let f = 0; f < n; f++) {
    for (const b of bones) {
      b.position.fromArray(tracks.get(`${b.name}.position`) as ArrayLike<number> as number[], 3 * f);
      b.quaternion.fromArray(tracks.get(`${b.name}.quaternion`) as ArrayLike<number> as number[], 4 * f);
    }
    skeleton.bones[0].updateMatrixWorld(true);
    frames.push(bones.map((b) => b.getWorldPosition(v).toArray()));
  }
  return { names: bones.map((b) => b.name), frames };
}

describe('forwardKinematics agrees with three.js BVHLoader', () => {
  it('random angles, mixed channel orders, position channels on an inner joint', () => {
    const rand = rng(3);
    const spec: SpecJoint[] = [
      { name: 'Hips', parent: -1, offset: [1, 2, 3], channels: ['Xposition', 'Yposition', 'Zposition', 'Yrotation', 'Xrotation', 'Zrotation'] },
      { name: 'Spine', parent: 0, offset: [0, 10, 1], channels: ['Zrotation', 'Yrotation', 'Xrotation'] },
      { name: 'Neck', parent: 1, offset: [0, 8, 0], channels: ['Zposition', 'Xposition', 'Yposition', 'Xrotation', 'Zrotation', 'Yrotation'], end: [0, 3, 1] },
      { name: 'Arm', parent: 1, offset: [5, 6, 0], channels: ['Xrotation', 'Yrotation', 'Zrotation'] },
      { name: 'Hand', parent: 3, offset: [12, 0, 0], channels: ['Yrotation', 'Zrotation', 'Xrotation'], end: [3, 0, 0] },
      { name: 'Leg', parent: 0, offset: [-3, -2, 0], channels: ['Zrotation', 'Xrotation', 'Yrotation'], end: [0, -15, 0] },
    ];
    const C = spec.reduce((s, j) => s + (j.channels?.length ?? 0), 0);
    const rows = Array.from({ length: 5 }, () => Array.from({ length: C }, () => Number(((rand() - 0.5) * 400).toFixed(3))));
    const text = buildBvh(spec, rows, 0.04);
    const fk = forwardKinematics(parseBvh(text));
    const three = threePositions(text);
    const mine = fk.names.map((n, i) => [n, i] as const).filter(([n]) => !n.endsWith('_end'));
    expect(three.names).toEqual(mine.map(([n]) => n));
    expect(three.frames).toHaveLength(5);
    three.frames.forEach((fr, f) => fr.forEach((p, k) => expectClose(p, pos(fk, f, mine[k][1]), 1e-3)));
  });
});

describe('rotation helpers', () => {
  const randomRotation = (rand: () => number): Mat3 => eulerToMatrix('ZYX', [(rand() - 0.5) * 360, (rand() - 0.5) * 180, (rand() - 0.5) * 360]);

  it('matrixToEuler inverts eulerToMatrix for all six orders, gimbal lock included', () => {
    const rand = rng(11);
    for (const order of EULER_ORDERS) {
      const cases: Vec3[] = Array.from({ length: 50 }, () => [(rand() - 0.5) * 360, (rand() - 0.5) * 180, (rand() - 0.5) * 360]);
      cases.push([30, 90, 20], [-40, -90, 10], [0, 89.99999, 5], [10, 0, 0]);
      for (const a of cases) {
        const m = eulerToMatrix(order, a);
        const back = eulerToMatrix(order, matrixToEuler(m, order));
        expectClose(back, m, 1e-9);
      }
    }
  });

  it('swing takes u to v minimally, fitRotation recovers a rotation from noisy pairs', () => {
    const rand = rng(5);
    const u: Vec3 = [1, 2, 3], v: Vec3 = [-2, 0.5, 1];
    const s = swing(u, v);
    const su = apply(s, u);
    expectClose(su.map((x) => x / Math.hypot(...su)), v.map((x) => x / Math.hypot(...v)), 1e-12);
    const axis: Vec3 = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    expectClose(apply(s, axis), axis, 1e-12); // minimal: it turns about u x v only
    expectClose(apply(swing([1, 0, 0], [-1, 0, 0]), [1, 0, 0]), [-1, 0, 0], 1e-12);
    expect(det3(swing([0, 1, 0], [0, -1, 0]))).toBeCloseTo(1, 12);
    for (let k = 0; k < 20; k++) {
      const R = randomRotation(rand);
      const from = Array.from({ length: 3 + (k % 3) }, () => [rand() - 0.5, rand() - 0.5, rand() - 0.5] as Vec3);
      const to = from.map((p) => apply(R, p));
      expectClose(fitRotation(from, to), R, 1e-9);
      expect(det3(fitRotation(from, to))).toBeCloseTo(1, 9);
    }
  });
});
