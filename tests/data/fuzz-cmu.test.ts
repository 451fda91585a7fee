/**
 * Fuzz (data tier): seeded mutations of the real CMU BVH files in
 * ../shared/data/cmu-bvh (or $HUMANMAC_DATA/cmu-bvh) and, more of them than
 * the default tier, of our own BVH files and share links. Same rule: every
 * input ends within 2 s with the module's own error and a clear message, or a
 * finite, sane result. Prints its counts. Skipped when the folder is missing.
 */
import { existsSync, readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { BvhError } from '../../src/bvh/error';
import { ShareError, decodeShare, encodeShare } from '../../src/share/codec';
import { tinyManifest } from '../unit/fixtures';
import { LIMIT_MS, bvhBases, fuzz, importRun, mutateBvh, mutateLink, orKeep, report, saneImport, saneView } from '../unit/fuzz';
import { synthView } from '../unit/share-synth';

const root = process.env.HUMANMAC_DATA ?? fileURLToPath(new URL('../../../shared/data', import.meta.url));
const dir = join(root, 'cmu-bvh');
const files = existsSync(dir) ? readdirSync(dir).filter((f) => f.endsWith('.bvh')).sort() : [];
if (!files.length) console.warn(`fuzz-cmu: no BVH files in ${dir}; set HUMANMAC_DATA to the data folder to run these tests`);

// The rule is per input (LIMIT_MS). The whole run's time is the machine's: the 3,000 CMU files took
// 309 s on a 2-core AMD EPYC, past the tier's 300 s default, so these tests allow 20 minutes.
const RUN_MS = 1_200_000;

describe.skipIf(!files.length)('fuzz (data tier)', () => {
  it('3,000 mutated CMU BVH files', () => {
    const bases = files.map((f) => readFileSync(join(dir, f), 'utf8'));
    for (const b of bases) expect(saneImport(importRun(b))).toBeNull();
    const c = fuzz({ seed: 21, n: 3000, bases, mutate: orKeep(mutateBvh), run: importRun, ownError: (e) => e instanceof BvhError, sane: saneImport, limitMs: LIMIT_MS });
    console.log(report('CMU BVH (data tier)', c));
    expect(c.tried).toBe(3000);
    expect(c.ok).toBeGreaterThan(100);
    expect([c.other, c.hangs, c.absurd]).toEqual([0, 0, 0]);
  }, RUN_MS);

  it('2,000 more mutated BVH files of our own', () => {
    const c = fuzz({ seed: 22, n: 2000, bases: bvhBases(), mutate: orKeep(mutateBvh), run: importRun, ownError: (e) => e instanceof BvhError, sane: saneImport, limitMs: LIMIT_MS });
    console.log(report('own BVH (data tier)', c));
    expect([c.other, c.hangs, c.absurd]).toEqual([0, 0, 0]);
  }, RUN_MS);

  it('4,000 mutated share links', () => {
    const man = tinyManifest();
    const bases = [1, 2, 3, 4].map((s) => encodeShare(synthView(man, { K: s, seed: 30 + s, mode: (['predict', 'switch', 'control', 'predict'] as const)[s - 1] }), man));
    const c = fuzz({ seed: 23, n: 4000, bases, mutate: orKeep(mutateLink), run: (p) => decodeShare(p, man), ownError: (e) => e instanceof ShareError, sane: saneView, limitMs: LIMIT_MS });
    console.log(report('share links (data tier)', c));
    expect([c.other, c.hangs, c.absurd]).toEqual([0, 0, 0]);
  }, RUN_MS);
});
