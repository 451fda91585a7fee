/** Pose-space x0 clipping (src/x0clip.ts): the radius from the bone chains, and what the clip does. */
import { describe, expect, it } from 'vitest';
import { dctForward, dctInverse, makeDct } from '../../src/dct';
import { parseManifest } from '../../src/manifest';
import { modelContext } from '../../src/predict';
import { clipRadius, clipX0 } from '../../src/x0clip';
import { tinyManifest } from './fixtures';

describe('x0 clipping', () => {
  it('gives each joint margin x its bone chain to the root', () => {
    // root, hip (0.1), knee (0.4), foot (0.4), spine (0.2), head (0.3)
    const r = clipRadius([-1, 0, 1, 2, 0, 4], [0, 0.1, 0.4, 0.4, 0.2, 0.3], 1.5);
    expect(Array.from(r).map((v) => +v.toFixed(9))).toEqual([0.15, 0.75, 1.35, 0.3, 0.75]);
    expect(() => clipRadius([-1, 2, 0], [0, 1, 1], 1)).toThrow(/joint 1 has parent 2/);
    expect(() => clipRadius([-1, 0], [0, 1, 1], 1)).toThrow(/2 entries/);
    expect(() => clipRadius([-1, 0], [0, 1], 0)).toThrow(/positive/);
  });

  it('pulls far joints back to their radius along their direction and leaves the rest alone', () => {
    const N = 30, L = 30, C = 6; // all coefficients kept: the DCT round trip is exact
    const dct = makeDct(N, L);
    const pose = new Float64Array(N * C);
    for (let f = 0; f < N; f++) {
      pose.set([0.3, 0.4, 0], f * C);                 // joint 0 at 0.5 m: inside its 1 m radius
      pose.set([f === 7 ? 3 : 0.1, 0, f === 7 ? 4 : 0.2], f * C + 3); // joint 1 at 5 m in frame 7
    }
    const spec = dctForward(dct, pose, C);
    const n = clipX0(dct, spec, C, 1, [1, 2]);
    expect(n).toBe(1);
    const back = dctInverse(dct, spec, C);
    expect(back[7 * C + 3]).toBeCloseTo(1.2, 9); // (3, 0, 4) * 2 / 5
    expect(back[7 * C + 5]).toBeCloseTo(1.6, 9);
    for (let i = 0; i < N * C; i++) if (i < 7 * C + 3 || i > 7 * C + 5) expect(back[i]).toBeCloseTo(pose[i], 9);
    // nothing beyond a radius: the spectrum is left bit for bit
    const inside = dctForward(dct, pose.map((v) => v / 10), C);
    const copy = inside.slice();
    expect(clipX0(dct, inside, C, 1, [1, 2])).toBe(0);
    expect(inside).toEqual(copy);
  });

  it('is on for a manifest with x0_clip and bone_lengths, off without', () => {
    const m = tinyManifest();
    expect(modelContext(m).clipRadius).toBeNull();
    const clipped = parseManifest({ ...JSON.parse(JSON.stringify(m)), x0_clip: 1.15 });
    const r = modelContext(clipped).clipRadius!;
    expect(r.length).toBe(m.joints.length - 1);
    expect(r[0]).toBeCloseTo(1.15 * m.bone_lengths![1], 12);
  });

  it('names a bad x0_clip field', () => {
    const base = JSON.parse(JSON.stringify(tinyManifest()));
    expect(() => parseManifest({ ...base, x0_clip: 0.5 }, 'x.json')).toThrow(/x\.json: field "x0_clip" must be a number in \[1, 10\], got 0\.5/);
    expect(() => parseManifest({ ...base, x0_clip: 'yes' }, 'x.json')).toThrow(/"x0_clip" must be a number/);
    const { bone_lengths: _b, ...noBones } = base;
    expect(() => parseManifest({ ...noBones, x0_clip: 1.2 }, 'x.json')).toThrow(/"x0_clip" needs "bone_lengths"/);
  });
});
