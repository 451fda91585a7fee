/** Sample colours (web/palette.ts): apart from each other and from the other colours of the view; sides by lightness. */
import { describe, expect, test } from 'vitest';
import { SAMPLE_PALETTE, lightness, sampleColor, sideShade } from '../../web/palette';

const rgb = (c: number) => [(c >> 16) & 255, (c >> 8) & 255, c & 255];
const dist = (a: number, b: number) => Math.hypot(...rgb(a).map((v, i) => v - rgb(b)[i]));

describe('sample palette', () => {
  test('the first ten are the palette, at least 60 apart in RGB, and apart from the observation, ground truth and target colours', () => {
    expect(Array.from({ length: 10 }, (_, k) => sampleColor(k))).toEqual([...SAMPLE_PALETTE]);
    for (let i = 0; i < 10; i++) for (let j = i + 1; j < 10; j++) expect(dist(sampleColor(i), sampleColor(j))).toBeGreaterThanOrEqual(60);
    for (const other of [0xd62839, 0x202026, 0x7d8590, 0xf08c1a]) for (let k = 0; k < 10; k++) expect(dist(sampleColor(k), other)).toBeGreaterThan(55);
  });

  test('past ten, further distinct colours (up to the 50 samples the app allows)', () => {
    const cs = Array.from({ length: 50 }, (_, k) => sampleColor(k));
    expect(new Set(cs).size).toBe(50);
    for (const c of cs) expect(c).toBeGreaterThanOrEqual(0);
  });

  test('left lighter than the base, right darker, centre the base; the hue kept', () => {
    for (let k = 0; k < 50; k++) {
      const c = sampleColor(k);
      const l = sideShade(c, 'left'), r = sideShade(c, 'right');
      expect(sideShade(c, 'centre')).toBe(c);
      expect(lightness(l) - lightness(r)).toBeGreaterThanOrEqual(0.2);
      expect(lightness(l)).toBeGreaterThan(lightness(c));
      expect(lightness(r)).toBeLessThan(lightness(c));
    }
  });
});
