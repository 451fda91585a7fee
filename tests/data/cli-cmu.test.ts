/**
 * Data tier: the CLI on the real CMU BVH files with the shipped default model, BVH and JSON out.
 * Skipped, with a message, when the data folder is missing.
 */
import { existsSync, mkdtempSync, readdirSync, readFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { run } from '../../src/cli/main';
import { readModelBvh } from '../../src/bvh';
import { parseManifest } from '../../src/manifest';

const root = process.env.HUMANMAC_DATA ?? fileURLToPath(new URL('../../../shared/data', import.meta.url));
const dir = join(root, 'cmu-bvh');
const files = existsSync(dir) ? readdirSync(dir).filter((f) => f.endsWith('.bvh')).sort() : [];
if (!files.length) console.warn(`cli-cmu: no BVH files in ${dir}; set HUMANMAC_DATA to the data folder to run these tests`);
const out = mkdtempSync(join(tmpdir(), 'hm-cli-cmu-'));
const manPath = fileURLToPath(new URL('../../public/models/h36m-web.fp16.json', import.meta.url));

describe.skipIf(!files.length)('CLI on CMU BVH files', () => {
  const man = parseManifest(JSON.parse(readFileSync(manPath, 'utf8')));
  it.each(files)('%s: predicts JSON with plausible samples', async (f) => {
    const o = join(out, `${f}.json`);
    // the manifest's defaults (DDIM 5, signal grid, x0 clipping). Without the clipping these
    // out-of-distribution clips blew up on the grids that start at t = 991 (75_02: joints 2.7-2.9 m
    // from the root at 5 signal / 8 linear steps, 1.6 m on the uniform grid); with it, 1.2-1.4 m
    await run(['predict', '--input', join(dir, f), '--out', o, '--samples', '3', '--start', '1'], () => undefined);
    const res = JSON.parse(readFileSync(o, 'utf8'));
    const w = res.windows[0];
    expect(w.samples.length).toBe(3);
    expect(w.samples[0].length).toBe(man.t_his + man.t_pred);
    // every predicted joint stays within 1.6 m of the root (a wrist's clip radius is 1.35 m) and is finite
    for (const s of w.samples) for (const fr of s) for (const p of fr) {
      expect(p.every(Number.isFinite)).toBe(true);
      expect(Math.hypot(p[0] - fr[0][0], p[1] - fr[0][1], p[2] - fr[0][2])).toBeLessThan(1.6);
    }
    // the observed frames come back in the sample (DCT-completion) up to the L = 20 truncation,
    // which smooths fast motions (running, basketball) by a few cm; the root is held, so compare
    // root-relative poses
    let err = 0, n = 0;
    for (let f = 0; f < man.t_his; f++) {
      const o = w.observed[f], s0 = w.samples[0][f];
      for (let j = 1; j < o.length; j++) {
        err += Math.hypot(o[j][0] - o[0][0] - (s0[j][0] - s0[0][0]), o[j][1] - o[0][1] - (s0[j][1] - s0[0][1]), o[j][2] - o[0][2] - (s0[j][2] - s0[0][2]));
        n++;
      }
    }
    expect(err / n).toBeLessThan(0.05);
  });
  it('writes BVH that re-imports to the JSON positions', async () => {
    const f = join(dir, files[0]);
    await run(['predict', '--input', f, '--out', join(out, 'a.json'), '--samples', '1', '--steps', '10', '--seed', '4'], () => undefined);
    await run(['predict', '--input', f, '--out', join(out, 'a.bvh'), '--samples', '1', '--steps', '10', '--seed', '4'], () => undefined);
    const js = JSON.parse(readFileSync(join(out, 'a.json'), 'utf8')).windows[0].samples[0] as number[][][];
    const back = readModelBvh(readFileSync(join(out, 'a.bvh'), 'utf8'), man);
    let worst = 0;
    js.forEach((fr, i) => fr.forEach((p, j) => {
      const o = (i * fr.length + j) * 3;
      worst = Math.max(worst, Math.hypot(back.data[o] - p[0], back.data[o + 1] - p[1], back.data[o + 2] - p[2]));
    }));
    expect(worst).toBeLessThan(1e-3);
  });
});
