/**
 * Fuzz (default tier): 2,300 seeded mutations of BVH files our code writes
 * (plain, z up / mm, the Bandai-Namco convention, a T-pose first frame) through
 * the whole import (parse, FK, retarget, resample, bone rescale, floor), and of
 * share links through decodeShare, and of motion JSON files. Passes only if every input ends within 2 s
 * with the module's own error and a clear message, or a finite, sane result.
 * Prints its counts.
 */
import { describe, expect, it } from 'vitest';
import { BvhError } from '../../src/bvh/error';
import { MotionJsonError, checkBoneLengths, parseMotionJson, resampleClip, type PositionsClip } from '../../src/motion-json';
import { ShareError, decodeShare, encodeShare } from '../../src/share/codec';
import { H36M, H36M_BONES, walkMotion } from './bvh-synth';
import { tinyManifest } from './fixtures';
import { LIMIT_MS, bvhBases, fuzz, importRun, mutateBvh, mutateLink, orKeep, report, saneImport, saneView } from './fuzz';
import { synthView } from './share-synth';

// the rule is per input (LIMIT_MS); the whole run's time is not: 1,600 BVH imports took 60.5 s in CI, past vitest's
// default of 60 s (two test files run at once on 2 cores), so each run here gets 5 minutes
const RUN_MS = 300_000;

describe('fuzz (default tier)', () => {
  it('1,600 mutated BVH files: clean BvhError or a sane motion, each within 2 s', () => {
    const c = fuzz({ seed: 12, n: 1600, bases: bvhBases(), mutate: orKeep(mutateBvh), run: importRun, ownError: (e) => e instanceof BvhError, sane: saneImport, limitMs: LIMIT_MS });
    console.log(report('BVH (default tier)', c));
    expect(c.tried).toBe(1600);
    expect(c.ok).toBeGreaterThan(50); // the mutations do not only break files
    expect(c.clean).toBeGreaterThan(500);
    expect([c.other, c.hangs, c.absurd]).toEqual([0, 0, 0]);
  }, RUN_MS);

  it('400 mutated share links: clean ShareError or a sane view, each within 2 s', () => {
    const man = tinyManifest();
    const bases = [synthView(man, { K: 1, seed: 3 }), synthView(man, { K: 3, seed: 4, mode: 'switch' }), synthView(man, { K: 2, seed: 5, mode: 'control' })].map((v) => encodeShare(v, man));
    const c = fuzz({ seed: 13, n: 400, bases, mutate: orKeep(mutateLink), run: (p) => decodeShare(p, man), ownError: (e) => e instanceof ShareError, sane: saneView, limitMs: LIMIT_MS });
    console.log(report('share links (default tier)', c));
    expect(c.tried).toBe(400);
    expect(c.ok).toBeGreaterThan(0);
    expect(c.clean).toBeGreaterThan(200);
    expect([c.other, c.hangs, c.absurd]).toEqual([0, 0, 0]);
  }, RUN_MS);

  it('300 mutated motion JSON files: clean MotionJsonError or a sane clip, each within 2 s', () => {
    const clip = (fps: number, n: number): string => {
      const m = walkMotion(n, fps);
      return JSON.stringify({ fps, joints: H36M.joints, frames: Array.from({ length: n }, (_, f) => H36M.joints.map((_, j) => Array.from(m.data.slice((f * 17 + j) * 3, (f * 17 + j) * 3 + 3)).map((v) => +v.toFixed(5)))) });
    };
    const run = (t: string): PositionsClip => {
      const c = parseMotionJson(t, H36M.joints, 'fuzz.json');
      checkBoneLengths(c, H36M.parents, H36M_BONES, 'fuzz.json');
      return resampleClip(c, 50);
    };
    const sane = (c: PositionsClip): string | null => {
      if (!(c.frames >= 1 && c.frames <= 400_000) || c.data.length !== c.frames * 51) return `frames ${c.frames}`;
      for (let i = 0; i < c.data.length; i++) if (!(Math.abs(c.data[i]) <= 100)) return `value ${c.data[i]}`;
      return null;
    };
    const c = fuzz({ seed: 14, n: 300, bases: [clip(50, 40), clip(30, 30), clip(120, 60)], mutate: orKeep(mutateBvh), run, ownError: (e) => e instanceof MotionJsonError, sane, limitMs: LIMIT_MS });
    console.log(report('motion JSON (default tier)', c));
    expect(c.ok).toBeGreaterThan(10);
    expect([c.other, c.hangs, c.absurd]).toEqual([0, 0, 0]);
  }, RUN_MS);
});
