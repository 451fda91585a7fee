/**
 * The model list's facts (src/model-facts.ts) and the software-adapter check
 * (src/adapter.ts). The shipped manifests are read as they are: the expected
 * percentages are computed here from their own metric rows, not copied.
 */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { softwareAdapter, softwareWarning } from '../../src/adapter';
import { type Manifest, type MetricRow, parseManifest } from '../../src/manifest';
import { compareAde, modelFacts, referenceOf, sizeMB } from '../../src/model-facts';

const DIR = join(import.meta.dirname, '..', '..', 'public', 'models');
const INDEX: { id: string; manifest: string; default?: boolean }[] = JSON.parse(readFileSync(join(DIR, 'index.json'), 'utf8')).models;
const SHIPPED = INDEX.map((e) => parseManifest(JSON.parse(readFileSync(join(DIR, e.manifest), 'utf8')), e.id));
const DEFAULT = (INDEX.find((e) => e.default) ?? INDEX[0]).id;

const row = (o: Partial<MetricRow>): MetricRow => ({ sampler: 'ddim', grid: 'signal', steps: 8, samples: 50, windows: 494, every: 10, APD: 5, ADE: 0.4, FDE: 0.5, MMADE: 0.5, MMFDE: 0.6, command: 'x', ...o });
const base = SHIPPED[0];
const fake = (id: string, metrics: MetricRow[], extra: Partial<Manifest> = {}): Manifest => ({ ...base, id, metrics, default_steps: 8, default_sampler: 'ddim', default_grid: 'signal', x0_clip: undefined, rigid: undefined, ...extra });

describe('compareAde', () => {
  it('compares rows measured the same way, preferring the model\'s default settings, then the app\'s pipeline', () => {
    const ref = fake('ref', [row({ steps: 5, ADE: 0.5 }), row({ ADE: 0.4 }), row({ ADE: 0.38, pipeline: 'ts' })]);
    const m = fake('m', [row({ steps: 5, ADE: 0.55 }), row({ ADE: 0.42 }), row({ ADE: 0.399, pipeline: 'ts' })]);
    const c = compareAde(m, ref)!;
    expect(c.row.pipeline).toBe('ts');
    expect(c.refAde).toBe(0.38);
    expect(c.delta).toBeCloseTo(0.399 / 0.38 - 1, 12);
    // without the ts rows: the default-steps python row, not the 5-step one
    const m2 = fake('m', [row({ steps: 5, ADE: 0.55 }), row({ ADE: 0.42 })]);
    expect(compareAde(m2, ref)!.delta).toBeCloseTo(0.42 / 0.4 - 1, 12);
  });

  it('compares a model with other defaults (a distilled student) at each one\'s own defaults', () => {
    const ref = fake('teacher', [row({ ADE: 0.41 }), row({ steps: 2, ADE: 0.6 }), row({ ADE: 0.4, first: 5 })]);
    const student = fake('student', [row({ steps: 2, ADE: 0.42 }), row({ steps: 8, ADE: 0.5 })], { default_steps: 2 });
    const c = compareAde(student, ref)!;
    expect(c.row.steps).toBe(2);
    expect(c.refRow.steps).toBe(8);
    expect(c.refRow.first).toBeUndefined(); // the same windows: every 10th from 0, not from 5
    expect(c.delta).toBeCloseTo(0.42 / 0.41 - 1, 12);
    // no row of the student at its defaults: the same settings for both
    const other = fake('student', [row({ steps: 8, ADE: 0.5 })], { default_steps: 2 });
    expect(compareAde(other, ref)!.delta).toBeCloseTo(0.5 / 0.41 - 1, 12);
  });

  it('compares at the conditioning each model samples with (rows without it: the manifest\'s mod_test, per window)', () => {
    const ref = fake('ref', [row({ ADE: 0.22 }), row({ ADE: 0.35, cond_per: 'window' }), row({ ADE: 0.21, cond_per: 'sample', mod_test: 0.5 })], { mod_test: 0.5, cond_per: 'sample' });
    const m = fake('m', [row({ ADE: 0.36, mod_test: 0.5 }), row({ ADE: 0.23, cond_per: 'sample', mod_test: 0.5 })], { mod_test: 0.5, cond_per: 'sample' });
    const c = compareAde(m, ref)!;
    expect([c.ade, c.refAde]).toEqual([0.23, 0.21]);
    // the per-window row of m meets the per-window rows of ref (the keyless one is per window at the manifest's 0.5)
    const w = compareAde(fake('m', [row({ ADE: 0.36, mod_test: 0.5, cond_per: 'window' })], { mod_test: 0.5, cond_per: 'sample' }), fake('ref', [row({ ADE: 0.35 })], { mod_test: 0.5 }))!;
    expect([w.ade, w.refAde]).toEqual([0.36, 0.35]);
  });

  it('does not compare rows on other windows, sample counts or grids', () => {
    const ref = fake('ref', [row({ windows: 4938, every: 1 })]);
    expect(compareAde(fake('m', [row({})]), ref)).toBeNull();
    expect(compareAde(fake('m', [row({ windows: 4938, every: 1, samples: 10 })]), ref)).toBeNull();
    expect(compareAde(fake('m', [row({ windows: 4938, every: 1, grid: 'uniform' })]), ref)).toBeNull();
    expect(compareAde(fake('m', [row({ first: 5 })]), fake('ref', [row({})]))).toBeNull();
    expect(compareAde(fake('m', [row({ windows: 4938, every: 1, ADE: 0.5 })]), ref)!.delta).toBeCloseTo(0.25, 12);
    expect(compareAde(fake('m', []), ref)).toBeNull();
  });
});

describe('modelFacts on the shipped manifests', () => {
  const refs = referenceOf(SHIPPED, DEFAULT);
  it('each model: its manifest\'s bytes, and the ADE change against the default of its dataset', () => {
    for (const m of SHIPPED) {
      const ref = refs.get(m.id)!;
      const text = modelFacts(m, ref, DEFAULT);
      console.log(`  ${m.id}: ${text}`);
      expect(text.startsWith(sizeMB(m.bytes))).toBe(true);
      expect(ref.dataset).toBe(m.dataset);
      if (m.id === DEFAULT) expect(text).toMatch(/ · default$/);
      else if (m.id !== ref.id) {
        const c = compareAde(m, ref);
        if (!c) expect(text).toMatch(/ADE not measured/);
        else {
          const pct = (c.ade / c.refAde - 1) * 100;
          expect(text).toContain(`${pct >= 0 ? '+' : '−'}${Math.abs(pct).toFixed(1)}% vs ${ref.id === DEFAULT ? 'default' : ref.id}`);
        }
      }
    }
    const def = SHIPPED.find((m) => m.id === DEFAULT)!;
    expect(refs.get(DEFAULT)).toBe(def);
  });
  it('sizes in decimal megabytes', () => {
    expect(sizeMB(8212935)).toBe('8.2 MB');
    expect(sizeMB(4020960)).toBe('4.0 MB');
  });
});

describe('softwareAdapter', () => {
  it('names SwiftShader as Chromium reports it, and other CPU renderers', () => {
    expect(softwareAdapter({ vendor: 'google', architecture: 'swiftshader', device: '', description: '', isFallbackAdapter: true })).toBe('SwiftShader');
    expect(softwareAdapter({ vendor: 'mesa', architecture: '', description: 'llvmpipe (LLVM 15.0.6, 256 bits)' })).toBe('llvmpipe');
    expect(softwareAdapter({ vendor: 'microsoft', description: 'Microsoft Basic Render Driver' })).toBe('Microsoft Basic Render Driver');
    expect(softwareAdapter({ vendor: '', architecture: '' }, true)).toBe('a fallback adapter');
    expect(softwareAdapter({ isFallbackAdapter: true })).toBe('a fallback adapter');
  });
  it('leaves hardware adapters alone', () => {
    expect(softwareAdapter({ vendor: 'nvidia', architecture: 'ampere', isFallbackAdapter: false })).toBeNull();
    expect(softwareAdapter({ vendor: 'apple', architecture: 'metal-3' })).toBeNull();
    expect(softwareAdapter({ vendor: 'intel', architecture: 'gen-12lp', description: 'hardware' })).toBeNull();
    expect(softwareAdapter({ vendor: 'amd', architecture: 'rdna-3', description: 'AMD Radeon, forward renderer' })).toBeNull();
    expect(softwareAdapter(null)).toBeNull();
  });
  it('the warning names the renderer and suggests WebAssembly', () => {
    expect(softwareWarning('SwiftShader')).toMatch(/SwiftShader, a software renderer.*WebAssembly/);
  });
});
