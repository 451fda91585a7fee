/** The built-in examples (public/examples, written by src/cli/examples.ts from the CMU clips): their index, files and acknowledgement. */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { DEFAULT_EXAMPLE } from '../../bench/common';
import { CMU_ACKNOWLEDGEMENT, CMU_CLIPS, scoreExample } from '../../src/cli/examples';
import { parseManifest } from '../../src/manifest';
import { parseMotionJson } from '../../src/motion-json';
import { modelDims } from '../../src/dims';

const ROOT = join(__dirname, '..', '..');

describe.each(['h36m-web', 'h36m-web-2step', 'humaneva-web'])('examples of %s', (id) => {
  const ix = JSON.parse(readFileSync(join(ROOT, 'public', 'examples', id, 'index.json'), 'utf8'));
  const man = parseManifest(JSON.parse(readFileSync(join(ROOT, 'public', 'models', `${id}.fp16.json`), 'utf8')), `${id}.fp16.json`);
  const { H, N } = modelDims(man);

  it('lists every CMU clip in order, labelled by its motion and source, the app opening on the bench default', () => {
    expect(ix.examples.map((e: { source: string }) => e.source)).toEqual(CMU_CLIPS.map((c) => `CMU ${c.file.replace('.bvh', '')}`));
    CMU_CLIPS.forEach((c, i) => expect(ix.examples[i].label).toBe(`${c.label} (CMU ${c.file.replace('.bvh', '')})`));
    expect(ix.examples[0].file).toBe(DEFAULT_EXAMPLE);
    expect(ix.acknowledgement).toBe(CMU_ACKNOWLEDGEMENT);
    expect(ix.examples.every((e: { label: string }) => !/generated/i.test(e.label))).toBe(true);
  });

  it('each file is a motion clip on the model skeleton: the observation and some real continuation, scored against zero-velocity', () => {
    for (const e of ix.examples) {
      const clip = parseMotionJson(readFileSync(join(ROOT, 'public', 'examples', id, e.file), 'utf8'), man.joints, e.file);
      expect(clip.fps).toBe(man.fps);
      expect(clip.frames).toBe(e.frames);
      expect(clip.frames).toBeGreaterThan(H + 10);
      expect(clip.frames).toBeLessThanOrEqual(N);
      expect(e.ground_truth_s).toBeCloseTo((clip.frames - H) / man.fps, 2);
      expect(e.ade_best_of_k).toBeGreaterThan(0);
      expect(e.ade_zero_velocity).toBeGreaterThan(0);
    }
  });
});

it('the acknowledgement is in NOTICE and on the page', () => {
  expect(readFileSync(join(ROOT, 'NOTICE'), 'utf8').replace(/\s+/g, ' ')).toContain(CMU_ACKNOWLEDGEMENT);
  expect(readFileSync(join(ROOT, 'index.html'), 'utf8')).toContain(CMU_ACKNOWLEDGEMENT);
});

it('scoreExample: best-of-K ADE over the frames the clip has, and zero-velocity', () => {
  // C = 3, H = 2, N = 5, a clip of 4 frames (2 of continuation); the clip moves 1 m per frame in x
  const clip = Float64Array.from([0, 0, 0, 1, 0, 0, 2, 0, 0, 3, 0, 0]);
  const motion = new Float64Array(2 * 5 * 3);
  motion.set([0, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0], 0);       // sample 0 stands still: 1 m, 2 m off
  motion.set([0, 0, 0, 1, 0, 0, 2, 0, 0, 3.5, 0, 0, 9, 9, 9], 15);    // sample 1: 0, 0.5 m off (frame 4 is past the clip)
  const s = scoreExample(motion, 2, clip, 4, 2, 5, 3);
  expect(s.frames).toBe(2);
  expect(s.ade).toBeCloseTo(0.25, 12);
  expect(s.zeroVelocity).toBeCloseTo(1.5, 12);
});
