/** writeBvh: exact round trip (parseBvh + forwardKinematics + unit/axis inverse), options, three.js BVHLoader, input checks. */
import { describe, expect, it } from 'vitest';
import { Vector3 } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { BvhError } from '../../src/bvh/error';
import { EULER_ORDERS } from '../../src/bvh/math';
import { parseBvh } from '../../src/bvh/parse';
import { readModelBvh, writeBvh, type BvhWriteOptions } from '../../src/bvh/write';
import type { Motion } from '../../src/bvh/motion';
import { H36M, HUMANEVA, maxError, walkMotion } from './bvh-synth';

const MM = 1e-3;

describe('writeBvh round trip', () => {
  it('rigid and non-rigid motions come back within 1 mm (default: y up, cm, ZYX)', () => {
    for (const noise of [0, 0.01, 0.05]) {
      const m = walkMotion(80, 50, { noise, seed: 2 });
      const back = readModelBvh(writeBvh(m, H36M), H36M);
      expect(back.fps).toBe(50);
      expect(back.frames).toBe(80);
      expect(maxError(m, back)).toBeLessThan(MM / 100);
    }
  });

  it('every unit, up axis and rotation order reads back within 1 mm', () => {
    const m = walkMotion(20, 60, { noise: 0.02, seed: 4 });
    for (const units of ['cm', 'm', 'mm', 'in'] as const) {
      for (const upAxis of ['y', 'z'] as const) {
        for (const rotationOrder of EULER_ORDERS) {
          const o: BvhWriteOptions = { units, upAxis, rotationOrder };
          expect(maxError(m, readModelBvh(writeBvh(m, H36M, o), H36M, o))).toBeLessThan(MM);
        }
      }
    }
  });

  it('bones whose length changes strongly per frame and joints far from the origin', () => {
    const m = walkMotion(30, 50, { seed: 9 });
    for (let f = 0; f < m.frames; f++) {
      for (let j = 0; j < m.joints; j++) {
        const i = (f * m.joints + j) * 3;
        const s = 1 + 0.3 * Math.sin(f + j);
        m.data[i] = m.data[i] * s + 40;
        m.data[i + 1] = m.data[i + 1] * s - 25;
        m.data[i + 2] *= s;
      }
    }
    expect(maxError(m, readModelBvh(writeBvh(m, H36M), H36M))).toBeLessThan(MM);
  });

  it('another skeleton (HumanEva-I), custom names, 1 frame', () => {
    const m: Motion = { fps: 60, joints: 15, frames: 1, data: new Float32Array(45) };
    for (let j = 0; j < 15; j++) m.data.set([Math.sin(j) * 0.3, Math.cos(j * 2) * 0.2, 1 + j * 0.03], j * 3);
    const names = HUMANEVA.joints.map((n) => `he_${n}`);
    const text = writeBvh(m, HUMANEVA, { names });
    expect(text).toContain('ROOT he_Pelvis');
    expect(maxError(m, readModelBvh(text, HUMANEVA, { names }))).toBeLessThan(MM);
  });

  it('lengthChannels: false writes rotations only below the root (helpers at branches); rigid-bone motions still read back', () => {
    const m = walkMotion(40, 50, { seed: 3 });
    const text = writeBvh(m, H36M, { lengthChannels: false });
    const b = parseBvh(text);
    const helpers = ['Hip_RHip', 'Hip_LHip', 'Hip_Spine', 'Thorax_Neck', 'Thorax_LShoulder', 'Thorax_RShoulder'];
    expect(b.joints.filter((j) => !j.endSite).map((j) => j.name).filter((n) => !H36M.joints.includes(n))).toEqual(helpers);
    expect(b.channelCount).toBe(6 + (16 + helpers.length) * 3);
    expect(b.joints.filter((j) => j.channels.length === 6).map((j) => j.name)).toEqual(['Hip']);
    expect(maxError(m, readModelBvh(text, H36M))).toBeLessThan(MM);
    for (const o of EULER_ORDERS) expect(maxError(m, readModelBvh(writeBvh(m, H36M, { lengthChannels: false, rotationOrder: o }), H36M))).toBeLessThan(MM);
    // non-rigid input: only the length changes are lost
    const noisy = walkMotion(40, 50, { seed: 3, noise: 0.005 });
    const e = maxError(noisy, readModelBvh(writeBvh(noisy, H36M, { lengthChannels: false }), H36M));
    expect(e).toBeGreaterThan(MM);
    expect(e).toBeLessThan(0.1);
  });
});

describe('writeBvh format', () => {
  it('hierarchy, offsets from frame 0 in cm y up, Frame Time = 1/fps', () => {
    const m = walkMotion(3, 50);
    const text = writeBvh(m, H36M);
    const b = parseBvh(text);
    expect(b.frameTime).toBeCloseTo(0.02, 10);
    const names = b.joints.filter((j) => !j.endSite).map((j) => j.name);
    expect(new Set(names)).toEqual(new Set(H36M.joints));
    expect(b.joints[0].offset).toEqual([0, 0, 0]);
    const rk = b.joints.find((j) => j.name === 'RKnee')!;
    const i = (a: number, j: number): number => m.data[j * 3 + a];
    // bone RHip -> RKnee of frame 0, metres z up -> cm y up: (x, z, -y) * 100
    expect(rk.offset[0]).toBeCloseTo((i(0, 2) - i(0, 1)) * 100, 3);
    expect(rk.offset[1]).toBeCloseTo((i(2, 2) - i(2, 1)) * 100, 3);
    expect(rk.offset[2]).toBeCloseTo(-(i(1, 2) - i(1, 1)) * 100, 3);
    expect(b.joints.filter((j) => j.endSite).map((j) => j.name).sort()).toEqual(['Head_end', 'LFoot_end', 'LWrist_end', 'RFoot_end', 'RWrist_end']);
    expect(text).toMatch(/CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation/);
    expect(text.endsWith('\n')).toBe(true);
  });

  it('rejects motions it cannot write', () => {
    const m = walkMotion(2, 50);
    expect(() => writeBvh({ ...m, joints: 15, data: new Float32Array(90) }, H36M)).toThrow(BvhError);
    expect(() => writeBvh({ ...m, data: m.data.slice(1) }, H36M)).toThrow(/cannot write motion/);
    const bad = { ...m, data: m.data.slice() };
    bad.data[7] = NaN;
    expect(() => writeBvh(bad, H36M)).toThrow(/non-finite/);
    expect(() => writeBvh(m, H36M, { names: H36M.joints.map(() => 'same') })).toThrow(/unique/);
    expect(() => writeBvh(m, H36M, { names: H36M.joints.map((n, i) => (i === 3 ? 'a{b' : n)) })).toThrow(/cannot be written/);
    expect(() => writeBvh(m, { ...H36M, parents: [-1, 0, 1, 2, -1, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15] })).toThrow(/only root/);
    expect(() => readModelBvh(writeBvh(m, H36M), HUMANEVA)).toThrow(/not a BVH of this skeleton: joints Pelvis, LAnkle, RAnkle missing/);
  });
});

/** Bone world positions per frame as three.js's BVHLoader animates them. */
function threeWorld(text: string): { names: string[]; frames: number[][][] } {
  const { skeleton, clip } = new BVHLoader().parse(text);
  const bones = skeleton.bones.filter((b) => b.name !== 'ENDSITE');
  const values = new Map(clip.tracks.map((t) => [t.name, Array.from(t.values)]));
  const out: number[][][] = [];
  const v = new Vector3();
  for (let f = 0; f < clip.tracks[0].times.length; f++) {
    for (const b of bones) {
      b.position.fromArray(values.get(`${b.name}.position`)!, 3 * f);
      b.quaternion.fromArray(values.get(`${b.name}.quaternion`)!, 4 * f);
    }
    skeleton.bones[0].updateMatrixWorld(true);
    out.push(bones.map((b) => b.getWorldPosition(v).toArray()));
  }
  return { names: bones.map((b) => b.name), frames: out };
}

describe('writeBvh output in three.js BVHLoader', () => {
  it('loads with the same joints and frames, and its bones sit where the motion is (1 mm)', () => {
    const m = walkMotion(25, 50, { noise: 0.02, seed: 6 });
    for (const rotationOrder of ['ZYX', 'ZXY', 'XYZ'] as const) {
      const three = threeWorld(writeBvh(m, H36M, { rotationOrder }));
      expect([...three.names].sort()).toEqual([...H36M.joints].sort());
      expect(three.frames).toHaveLength(25);
      three.frames.forEach((bones, f) =>
        bones.forEach((p, k) => {
          const j = H36M.joints.indexOf(three.names[k]);
          const i = (f * 17 + j) * 3;
          // cm y up -> metres z up: (x, y, z) -> (x, -z, y) / 100
          const e = Math.hypot(p[0] / 100 - m.data[i], -p[2] / 100 - m.data[i + 1], p[1] / 100 - m.data[i + 2]);
          expect(e).toBeLessThan(MM);
        }),
      );
    }
  });
});
