/**
 * Data tier, on the real CMU BVH files: the built-in examples are what the project's importer makes
 * of them (regenerate with `npm run examples`), and rigid samples keep the observed bone lengths on
 * real BVH (median and 99th percentile of the bone-length error over every predicted frame).
 * Skipped, with a message, when the data folder is missing.
 */
import { existsSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import * as ortNode from 'onnxruntime-node';
import { CMU_CLIPS } from '../../src/cli/examples';
import { importBvhClip } from '../../src/cli/bvh-io';
import { parseManifest } from '../../src/manifest';
import { parseMotionJson } from '../../src/motion-json';
import { createNoiseModel, type OrtRuntime } from '../../src/ort';
import { modelContext, predict } from '../../src/predict';
import { boneDeviations, observedLengths } from '../../src/rigid';
import { observedWindows } from '../../src/windows';

const root = process.env.HUMANMAC_DATA ?? fileURLToPath(new URL('../../../shared/data', import.meta.url));
const dir = join(root, 'cmu-bvh');
const have = existsSync(join(dir, CMU_CLIPS[0].file));
if (!have) console.warn(`examples-cmu: no CMU BVH files in ${dir}; set HUMANMAC_DATA to the data folder to run these tests`);
const ROOT = fileURLToPath(new URL('../..', import.meta.url));

describe.skipIf(!have).each(['h36m-web', 'h36m-web-2step', 'humaneva-web'])('%s on the CMU clips', (id) => {
  const manifest = parseManifest(JSON.parse(readFileSync(join(ROOT, 'public', 'models', `${id}.fp16.json`), 'utf8')), `${id}.fp16.json`);
  const ix = JSON.parse(readFileSync(join(ROOT, 'public', 'examples', id, 'index.json'), 'utf8'));

  it('every example is the importer\'s clip of its CMU file, from its first motion frame', () => {
    CMU_CLIPS.forEach((c, i) => {
      const clip = importBvhClip(readFileSync(join(dir, c.file), 'utf8'), manifest, c.file);
      const ex = parseMotionJson(readFileSync(join(ROOT, 'public', 'examples', id, ix.examples[i].file), 'utf8'), manifest.joints, ix.examples[i].file);
      expect(ex.frames).toBe(Math.min(clip.frames, manifest.t_his + manifest.t_pred));
      let worst = 0;
      for (let v = 0; v < ex.data.length; v++) worst = Math.max(worst, Math.abs(ex.data[v] - clip.data[v]));
      expect(worst).toBeLessThanOrEqual(5.1e-5);      // the files keep 4 decimals (0.1 mm)
    });
  });

  it('rigid end: bone lengths held on real BVH (median <= 0.5 %, 99th percentile <= 2 %); off: they drift', async () => {
    const ctx = modelContext(manifest);
    const model = await createNoiseModel(ortNode as unknown as OrtRuntime, new Uint8Array(readFileSync(join(ROOT, 'public', 'models', manifest.onnx))), manifest,
      { backend: 'cpu', executionProviders: ['cpu'], threads: 2, reason: 'test' });
    const stats: Record<string, number[]> = { off: [], end: [] };
    for (const c of CMU_CLIPS) {
      const clip = importBvhClip(readFileSync(join(dir, c.file), 'utf8'), manifest, c.file);
      const windows = observedWindows(ctx, clip.data, [0]);
      const lengths = observedLengths(windows[0].observed, ctx.H, manifest.parents);
      for (const rigid of ['off', 'end'] as const) {
        const res = await predict(model, ctx, { windows, mode: 'predict', samples: 10, steps: manifest.default_steps, grid: manifest.default_grid, seed: 1, rigid });
        for (let k = 0; k < 10; k++) {
          for (const v of boneDeviations(res.motion, (k * ctx.N + ctx.H) * ctx.C, ctx.N - ctx.H, manifest.parents, lengths)) if (Number.isFinite(v)) stats[rigid].push(v);
        }
      }
    }
    await model.release();
    const q = (a: number[], p: number) => a.slice().sort((x, y) => x - y)[Math.floor(p * (a.length - 1))];
    const pct = (v: number) => `${(100 * v).toFixed(3)} %`;
    console.log(`  ${id}, 8 CMU clips x 10 samples, bone-length error over the predicted frames: off median ${pct(q(stats.off, 0.5))}, p99 ${pct(q(stats.off, 0.99))}; end median ${pct(q(stats.end, 0.5))}, p99 ${pct(q(stats.end, 0.99))}`);
    expect(q(stats.end, 0.5)).toBeLessThanOrEqual(0.005);
    expect(q(stats.end, 0.99)).toBeLessThanOrEqual(0.02);
    expect(q(stats.off, 0.5)).toBeGreaterThan(0.01);
  });
});
