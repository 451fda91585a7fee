/** Motion helpers: create, get/set, slice, resample. */
import { describe, expect, it } from 'vitest';
import { createMotion, getJoint, resampleMotion, resampledFrameCount, setJoint, sliceFrames } from '../../src/bvh/motion';

describe('Motion helpers', () => {
  it('get/set a joint, bounds checked', () => {
    const m = createMotion(3, 2, 50);
    setJoint(m, 2, 1, [1, 2, 3]);
    expect(getJoint(m, 2, 1)).toEqual([1, 2, 3]);
    expect(Array.from(m.data.slice(15, 18))).toEqual([1, 2, 3]);
    expect(() => getJoint(m, 3, 0)).toThrow(RangeError);
    expect(() => setJoint(m, 0, 2, [0, 0, 0])).toThrow(RangeError);
    expect(() => createMotion(2, 2, 50, new Float32Array(5))).toThrow(/expected frames\*joints\*3 = 12/);
    expect(() => createMotion(2, 2, 0)).toThrow(/fps/);
  });

  it('sliceFrames copies a clamped range', () => {
    const m = createMotion(4, 1, 10, Float32Array.from({ length: 12 }, (_, i) => i));
    const s = sliceFrames(m, 1, 3);
    expect(s.frames).toBe(2);
    expect(Array.from(s.data)).toEqual([3, 4, 5, 6, 7, 8]);
    s.data[0] = 99;
    expect(m.data[3]).toBe(3);
    expect(sliceFrames(m, 3, 100).frames).toBe(1);
    expect(sliceFrames(m, 5).frames).toBe(0);
  });

  it('resampleMotion interpolates linearly', () => {
    const m = createMotion(5, 1, 100, Float32Array.from({ length: 15 }, (_, i) => Math.floor(i / 3) * 10 + (i % 3)));
    const down = resampleMotion(m, 50);
    expect(down.frames).toBe(3);
    expect(Array.from(down.data.filter((_, i) => i % 3 === 0))).toEqual([0, 20, 40]);
    const up = resampleMotion(m, 400);
    expect(up.frames).toBe(17);
    expect(up.data[3 * 1]).toBeCloseTo(2.5, 5);
    expect(up.data[3 * 16]).toBeCloseTo(40, 5);
    const odd = resampleMotion(m, 30); // times 0, 1/30, 2/30, 3/30 -> frames 0, 3.33, 6.67 > 4 stops
    expect(odd.frames).toBe(2);
    expect(odd.data[3]).toBeCloseTo(33.333, 3);
    expect(resampledFrameCount(129, 120, 50)).toBe(54);
    expect(resampleMotion(m, 100).data).toEqual(m.data);
  });
});
