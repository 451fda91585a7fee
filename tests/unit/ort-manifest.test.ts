/** The onnxruntime adapter (backend choice, model checks) and manifest validation. */
import { describe, expect, it } from 'vitest';
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import * as ort from 'onnxruntime-web';
import * as ortNode from 'onnxruntime-node';
import { chooseBackend, createNoiseModel, ModelError, verifyModelBytes, wasmThreads } from '../../src/ort';
import { parseManifest, ManifestError } from '../../src/manifest';
import { maxAbsDiff, tinyBytes, tinyManifest } from './fixtures';

const wasm = { backend: 'wasm' as const, executionProviders: ['wasm'], threads: 1, reason: 'test' };

describe('chooseBackend', () => {
  it('uses WASM threads only when cross-origin isolated, as many as the measured table gives', () => {
    expect([1, 2, 3, 4, 8, 16].map(wasmThreads)).toEqual([1, 1, 2, 2, 4, 4]);
    expect(wasmThreads(NaN)).toBe(1);
    expect(chooseBackend({ wantWebGPU: false, hasWebGPU: false, crossOriginIsolated: true, hardwareConcurrency: 8 }).threads).toBe(4);
    expect(chooseBackend({ wantWebGPU: false, hasWebGPU: false, crossOriginIsolated: true, hardwareConcurrency: 2 }).threads).toBe(1);
    const c = chooseBackend({ wantWebGPU: false, hasWebGPU: true, crossOriginIsolated: false, hardwareConcurrency: 8 });
    expect(c.threads).toBe(1);
    expect(c.reason).toMatch(/not cross-origin isolated/);
  });
  it('takes an explicit thread count (?threads=N) over the table, only when isolated', () => {
    expect(chooseBackend({ wantWebGPU: false, hasWebGPU: false, crossOriginIsolated: true, hardwareConcurrency: 2, threads: 2 }).threads).toBe(2);
    expect(chooseBackend({ wantWebGPU: false, hasWebGPU: false, crossOriginIsolated: true, hardwareConcurrency: 2, threads: 3 }).reason).toMatch(/3 threads/);
    expect(chooseBackend({ wantWebGPU: false, hasWebGPU: false, crossOriginIsolated: true, hardwareConcurrency: 4, threads: 0 }).threads).toBe(2);
    expect(chooseBackend({ wantWebGPU: false, hasWebGPU: false, crossOriginIsolated: false, hardwareConcurrency: 2, threads: 2 }).threads).toBe(1);
  });
  it('falls back from WebGPU with a reason', () => {
    expect(chooseBackend({ wantWebGPU: true, hasWebGPU: true, hasAdapter: true, crossOriginIsolated: true, hardwareConcurrency: 4 }).executionProviders).toEqual(['webgpu', 'wasm']);
    const none = chooseBackend({ wantWebGPU: true, hasWebGPU: false, crossOriginIsolated: true, hardwareConcurrency: 4 });
    expect(none.backend).toBe('wasm');
    expect(none.reason).toMatch(/WebGPU is not available/);
    expect(chooseBackend({ wantWebGPU: true, hasWebGPU: true, hasAdapter: false, crossOriginIsolated: true, hardwareConcurrency: 4 }).reason).toMatch(/no adapter/);
  });
});

describe('model checks', () => {
  const m = tinyManifest();
  it('refuses bytes whose size or sha256 differ from the manifest', async () => {
    const b = tinyBytes();
    await expect(verifyModelBytes(b.subarray(0, b.length - 1), m)).rejects.toThrow(/bytes, the manifest says/);
    const flipped = b.slice();
    flipped[1000] ^= 1;
    await expect(verifyModelBytes(flipped, m)).rejects.toThrow(/sha256/);
    await expect(verifyModelBytes(b, m)).resolves.toBeUndefined();
  });
  it('refuses a malformed model file with a ModelError', async () => {
    const junk = new TextEncoder().encode('this is not an onnx model at all');
    await expect(createNoiseModel(ort as never, junk, m, wasm, { skipVerify: true })).rejects.toBeInstanceOf(ModelError);
  });
  it('onnxruntime-web (WASM) and onnxruntime-node agree on the tiny model', async () => {
    const a = await createNoiseModel(ort as never, tinyBytes(), m, wasm);
    const b = await createNoiseModel(ortNode as never, tinyBytes(), m, { backend: 'cpu', executionProviders: ['cpu'], threads: 1, reason: 'test' });
    const B = 3, n = B * m.n_pre * m.channels;
    const x = new Float32Array(n).map((_, i) => Math.sin(i));
    const c = new Float32Array(n).map((_, i) => Math.cos(i));
    const t = Int32Array.from([1, 500, 991]);
    const cm = Float32Array.from([1, 0, 1]);
    const ea = await a.eps(x, t, c, cm, B), eb = await b.eps(x, t, c, cm, B);
    expect(maxAbsDiff(ea, eb)).toBeLessThan(1e-5);
    // the output depends on t and on the condition when cond_mask = 1 only
    const c2 = c.map((v) => v + 1);
    const ec = await a.eps(x, t, c2, cm, B);
    const per = m.n_pre * m.channels;
    expect(maxAbsDiff(ec.subarray(per, 2 * per), ea.subarray(per, 2 * per))).toBe(0);
    expect(maxAbsDiff(ec.subarray(0, per), ea.subarray(0, per))).toBeGreaterThan(1e-4);
    await a.release();
    await b.release();
  });
});

describe('parseManifest', () => {
  const good = () => JSON.parse(JSON.stringify(tinyManifest()));
  it('accepts the fixture manifest', () => {
    expect(parseManifest(good()).joints.length).toBe(17);
  });
  const cases: [string, (m: Record<string, unknown>) => void, RegExp][] = [
    ['not an object', () => undefined, /not a JSON object/],
    ['newer format', (m) => { m.format = 99; }, /unsupported format/],
    ['bad sha', (m) => { m.sha256 = 'xyz'; }, /sha256/],
    ['channels', (m) => { m.channels = 47; }, /channels/],
    ['parents', (m) => { (m.parents as number[])[3] = 9; }, /parents/],
    ['steps', (m) => { m.default_steps = 7; }, /default_steps/],
    ['grid name', (m) => { m.default_grid = 'cubic'; }, /field "default_grid" must be one of uniform, quadratic, linear, signal, got "cubic"/],
    ['grid type', (m) => { m.default_grid = 1; }, /default_grid/],
    ['non-divisor steps, uniform grid', (m) => { m.default_steps = 12; m.default_grid = 'uniform'; }, /"default_steps" must divide noise_steps/],
    ['non-divisor steps, no grid', (m) => { m.default_steps = 12; delete m.default_grid; }, /"default_steps" must divide noise_steps/],
    ['all the steps, uniform grid', (m) => { m.default_steps = 1000; m.default_grid = 'uniform'; }, /"default_steps" must divide noise_steps and be below it/],
    ['no noise steps', (m) => { m.noise_steps = 0; }, /noise_steps/],
    ['zero steps, linear grid', (m) => { m.default_steps = 0; m.default_grid = 'linear'; }, /"default_steps" must be in 1\.\.990 for default_grid linear/],
    ['too many steps, linear grid', (m) => { m.default_steps = 995; m.default_grid = 'linear'; }, /"default_steps" must be in 1\.\.990/],
    ['groups', (m) => { (m.groups as Record<string, number[]>).torso = [99]; }, /groups.torso/],
    ['mod_test', (m) => { m.mod_test = 2; }, /mod_test/],
    ['missing id', (m) => { delete m.id; }, /"id"/],
  ];
  it('reads default_grid: absent is uniform; 12 steps are fine on the non-uniform grids', () => {
    const { default_grid: _g, ...noGrid } = good();
    expect(parseManifest(noGrid).default_grid).toBeUndefined();
    for (const g of ['linear', 'quadratic', 'signal']) {
      const m = { ...good(), default_grid: g, default_steps: 12 };
      const p = parseManifest(m);
      expect(p.default_grid).toBe(g);
      expect(p.default_steps).toBe(12);
    }
    expect(parseManifest({ ...good(), default_grid: 'uniform', default_steps: 20 }).default_grid).toBe('uniform');
  });
  it('accepts every shipped manifest', () => {
    const dir = join(__dirname, '..', '..', 'public', 'models');
    const files: string[] = JSON.parse(readFileSync(join(dir, 'index.json'), 'utf8')).models.map((e: { manifest: string }) => e.manifest);
    expect(files.length).toBeGreaterThan(0);
    for (const f of files) expect(() => parseManifest(JSON.parse(readFileSync(join(dir, f), 'utf8')), f)).not.toThrow();
  });
  it.each(cases)('names the problem: %s', (_n, mutate, re) => {
    const m = good();
    mutate(m);
    const input = _n === 'not an object' ? [1, 2] : m;
    expect(() => parseManifest(input, 'x.json')).toThrow(ManifestError);
    expect(() => parseManifest(input, 'x.json')).toThrow(re);
  });
});
