/** DCT, schedule, RNG, completion masks and the sampler API (progress, cancellation, batching). */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { dctForward, dctInverse, dctMatrix, makeDct } from '../../src/dct';
import { completionInputs, mergeSpectrum, padObservation, projectMask } from '../../src/completion';
import { cosineAlphaBar, ddimTimesteps, timeGrid, validStepCounts } from '../../src/schedule';
import { Rng } from '../../src/rng';
import { ddimStep, dpmppStep, sample, seededNoise, stepFunction, type NoiseModel } from '../../src/sampler';
import { buildProblem, condDraws, condSamples, modelContext, predict } from '../../src/predict';
import { FIXTURES, maxAbsDiff, tinyManifest } from './fixtures';

const AB = cosineAlphaBar(1000);

const fx = (name: string) => JSON.parse(readFileSync(join(FIXTURES, name), 'utf8'));

describe('DCT', () => {
  it('is orthonormal and matches the Python matrices', () => {
    const N = 125;
    const D = dctMatrix(N);
    let worst = 0;
    for (let a = 0; a < N; a += 7) for (let b = 0; b < N; b += 5) {
      let s = 0;
      for (let i = 0; i < N; i++) s += D[a * N + i] * D[b * N + i];
      worst = Math.max(worst, Math.abs(s - (a === b ? 1 : 0)));
    }
    expect(worst).toBeLessThan(1e-12);
    for (const [name, L] of [['h36m', 20], ['humaneva', 10]] as const) {
      const ref = fx('dct.json')[name];
      const d = makeDct(ref.N, L);
      expect(maxAbsDiff(d.fwd, ref.dct_L.flat())).toBeLessThan(1e-12);
      expect(maxAbsDiff(d.inv, ref.idct_L.flat())).toBeLessThan(1e-12);
    }
  });
  it('round-trips band-limited motions and projects others onto the first L coefficients', () => {
    const d = makeDct(125, 20);
    const C = 3;
    const y = new Float64Array(20 * C).map((_, i) => Math.sin(i));
    const x = dctInverse(d, y, C);
    expect(maxAbsDiff(dctForward(d, x, C), y)).toBeLessThan(1e-12);
  });
});

describe('schedule', () => {
  it('matches the Python alpha_bar and grids', () => {
    const ref = fx('schedule.json');
    expect(maxAbsDiff(cosineAlphaBar(1000), ref.alpha_bar)).toBeLessThan(1e-12);
    for (const s of ['100', '50', '20', '10', '5']) {
      const g = ddimTimesteps(Number(s));
      expect(g.t).toEqual(ref.grids[s].timesteps);
      expect(g.prev).toEqual(ref.grids[s].prev);
    }
  });
  it('refuses step counts that do not divide T or reach T', () => {
    expect(() => ddimTimesteps(7)).toThrow(RangeError);
    expect(() => ddimTimesteps(1000)).toThrow(RangeError);
    expect(validStepCounts()).not.toContain(1000);
    expect(validStepCounts()).toContain(100);
  });
  it('builds the same linear, quadratic and signal grids as Python', () => {
    const ref = fx('schedule.json');
    for (const kind of ['linear', 'quadratic', 'signal'] as const) {
      for (const [s, g] of Object.entries(ref.other_grids[kind]) as [string, { timesteps: number[]; prev: number[] }][]) {
        const got = timeGrid(Number(s), AB, kind);
        expect(got.t).toEqual(g.timesteps);
        expect(got.prev).toEqual(g.prev);
      }
    }
  });
  it('spaces the linear grid evenly from 0 to 991 for any step count', () => {
    const g = timeGrid(10, AB, 'linear');
    expect(g.t).toEqual([99, 198, 297, 396, 496, 595, 694, 793, 892, 991]);
    expect(g.prev).toEqual([0, 99, 198, 297, 396, 496, 595, 694, 793, 892]);
    expect(timeGrid(12, AB, 'linear').t.length).toBe(12);   // 12 does not divide 1000: fine off the uniform grid
    expect(() => timeGrid(12, AB, 'uniform')).toThrow(RangeError);
  });
  it('spaces the signal grid evenly in sqrt(alpha_bar), denser at high noise', () => {
    const sab = Array.from(cosineAlphaBar(1000), Math.sqrt);
    for (const s of [4, 6, 8, 10, 20]) {
      const g = timeGrid(s, AB, 'signal');
      expect(g.t.length).toBe(s);
      expect(g.t[s - 1]).toBe(991);
      expect(g.prev[0]).toBe(0);
      const pts = [0, ...g.t];
      const step = (1 - sab[991]) / s;
      for (let k = 1; k < s; k++) expect(Math.abs(sab[pts[k]] - (1 - k * step))).toBeLessThan(1e-3); // sqrt(alpha_bar) moves < 2e-3 per timestep
      // steps in t grow toward t = 0: the first (lowest-noise) step is the longest
      const widths = pts.slice(1).map((v, i) => v - pts[i]);
      expect(widths[0]).toBe(Math.max(...widths));
      expect(widths[s - 1]).toBeLessThan(widths[0]);
    }
    expect(timeGrid(8, AB, 'signal').t).toEqual([313, 452, 562, 658, 747, 831, 912, 991]);
  });
  it('builds a strictly increasing quadratic grid ending at 991', () => {
    for (const s of [3, 5, 10, 20, 100, 500]) {
      const g = timeGrid(s, AB, 'quadratic');
      expect(g.t.length).toBe(s);
      expect(g.t[s - 1]).toBe(991);
      expect(g.prev[0]).toBe(0);
      for (let i = 1; i < s; i++) expect(g.t[i]).toBeGreaterThan(g.t[i - 1]);
      expect(g.prev.slice(1)).toEqual(g.t.slice(0, -1));
    }
  });
  it('builds the signal grid from the schedule it is given, not the default one', () => {
    const other = cosineAlphaBar(1000, 0.05);
    const a = timeGrid(8, AB, 'signal'), b = timeGrid(8, other, 'signal');
    expect(b.t).not.toEqual(a.t);
    const sab = Array.from(other, Math.sqrt);
    const pts = [0, ...b.t];
    for (let k = 1; k < 8; k++) expect(Math.abs(sab[pts[k]] - (1 - (k / 8) * (1 - sab[991])))).toBeLessThan(2e-3);
    // the other grids depend on T alone
    expect(timeGrid(8, other, 'quadratic')).toEqual(timeGrid(8, AB, 'quadratic'));
  });
});

describe('step functions', () => {
  const x = Float64Array.from({ length: 12 }, (_, i) => Math.sin(i + 1));
  const eps = Float64Array.from({ length: 12 }, (_, i) => 0.5 * Math.cos(2 * i));
  const abT = AB[500], abP = AB[400];
  it('ddimStep: x0 by Eq. 4, then sqrt(ab_prev) x0 + sqrt(1 - ab_prev) eps', () => {
    const { x: next, x0 } = ddimStep(x, eps, abT, abP);
    for (let j = 0; j < 12; j++) {
      expect(x0[j]).toBeCloseTo((x[j] - Math.sqrt(1 - abT) * eps[j]) / Math.sqrt(abT), 12);
      expect(next[j]).toBeCloseTo(Math.sqrt(abP) * x0[j] + Math.sqrt(1 - abP) * eps[j], 12);
    }
    // a step to the same noise level leaves the sample where it is
    expect(maxAbsDiff(ddimStep(x, eps, abT, abT).x, x)).toBeLessThan(1e-12);
  });
  it('ddimStep with a clip steps along the clipped x0 (eps re-derived from it)', () => {
    const clip = (x0: Float64Array) => { x0.fill(0); return true; };
    const { x: next, x0 } = ddimStep(x, eps, abT, abP, clip);
    expect(Array.from(x0)).toEqual(Array(12).fill(0));
    // x0 = 0: eps' = x / sqrt(1 - ab_t), so x_prev = sqrt((1 - ab_prev) / (1 - ab_t)) x
    for (let j = 0; j < 12; j++) expect(next[j]).toBeCloseTo(Math.sqrt((1 - abP) / (1 - abT)) * x[j], 12);
  });
  it('dpmppStep: first order is the DDIM step; a constant x0 history changes nothing', () => {
    const ref = ddimStep(x, eps, abT, abP);
    const first = dpmppStep(x, ref.x0, abT, abP, null);
    expect(maxAbsDiff(first.x, ref.x)).toBeLessThan(1e-12);
    const second = dpmppStep(x, ref.x0, abT, abP, { x0: ref.x0, h: 0.3 });
    expect(maxAbsDiff(second.x, ref.x)).toBeLessThan(1e-12);
    const moved = dpmppStep(x, ref.x0, abT, abP, { x0: new Float64Array(12), h: first.h });
    expect(maxAbsDiff(moved.x, ref.x)).toBeGreaterThan(1e-3);
    expect(first.h).toBeCloseTo(Math.log(Math.sqrt(abP / (1 - abP))) - Math.log(Math.sqrt(abT / (1 - abT))), 12);
  });
});

describe('rng', () => {
  it('is reproducible per seed and roughly standard normal', () => {
    const a = new Rng(42).normals(20000), b = new Rng(42).normals(20000), c = new Rng(43).normals(10);
    expect(Array.from(a)).toEqual(Array.from(b));
    expect(Array.from(c)).not.toEqual(Array.from(a.subarray(0, 10)));
    const mean = a.reduce((s, v) => s + v, 0) / a.length;
    const varr = a.reduce((s, v) => s + (v - mean) ** 2, 0) / a.length;
    expect(Math.abs(mean)).toBeLessThan(0.03);
    expect(Math.abs(varr - 1)).toBeLessThan(0.05);
  });
});

describe('completion', () => {
  const H = 25, N = 125, C = 6;
  const obs = new Float64Array(H * C).map((_, i) => Math.cos(i / 7));
  it('pads with the last observed frame', () => {
    const p = padObservation(obs, H, N, C);
    for (let c = 0; c < C; c++) expect(p[(N - 1) * C + c]).toBe(obs[(H - 1) * C + c]);
  });
  it('switch holds the target at the end and keeps a late observation-only mask', () => {
    const target = new Float64Array(50 * C).fill(0.5);
    const ci = completionInputs(obs, H, N, C, { mode: 'switch', target });
    expect(ci.mask[(N - 1) * C]).toBe(1);
    expect(ci.mask[60 * C]).toBe(0);
    expect(ci.lateMask![(N - 1) * C]).toBe(0);
    expect(ci.known[(N - 1) * C]).toBe(0.5);
  });
  it('control marks every frame of the chosen joints', () => {
    const reference = new Float64Array(N * C).fill(2);
    const ci = completionInputs(obs, H, N, C, { mode: 'control', reference, parts: ['b'], groups: { a: [0], b: [1] } });
    expect(ci.mask[100 * C + 3]).toBe(1);
    expect(ci.mask[100 * C + 0]).toBe(0);
    expect(ci.known[100 * C + 3]).toBe(2);
    expect(() => completionInputs(obs, H, N, C, { mode: 'control', reference, parts: ['zzz'], groups: { a: [0] } })).toThrow(/unknown body part/);
  });
  it('the L x L projection merge equals merging in time', () => {
    const d = makeDct(N, 20);
    const ci = completionInputs(obs, H, N, C, { mode: 'switch', target: new Float64Array(50 * C).fill(0.3) });
    const a = new Float64Array(20 * C).map((_, i) => Math.sin(i * 1.3));
    const y = new Float64Array(20 * C).map((_, i) => Math.cos(i * 0.7));
    const ka = dctInverse(d, a, C), ky = dctInverse(d, y, C);
    const merged = ka.map((v, i) => ci.mask[i] * v + (1 - ci.mask[i]) * ky[i]);
    const expected = dctForward(d, merged, C);
    const got = y.slice();
    mergeSpectrum(projectMask(d, ci.mask, C), got, a, 0);
    expect(maxAbsDiff(got, expected)).toBeLessThan(1e-12);
  });
});

/** eps = 0: DDIM then just rescales x0 = x / sqrt(ab); useful for API tests. */
const zeroModel = (calls: number[]): NoiseModel => ({
  async eps(x, _t, _c, _m, B) { calls.push(B); return new Float32Array(x.length); },
});

describe('sampler API', () => {
  const m = tinyManifest();
  const ctx = modelContext(m);
  const observed = new Float64Array(ctx.H * ctx.C).map((_, i) => 0.1 * Math.sin(i / 11));
  it('reports every step, batches windows x samples in one call, same seed same samples', async () => {
    const calls: number[] = [];
    const steps: number[] = [];
    const req = { windows: [{ observed }, { observed }], mode: 'predict' as const, samples: 3, steps: 10, seed: 5, onStep: (s: { step: number }) => { steps.push(s.step); } };
    const a = await predict(zeroModel(calls), ctx, req);
    const b = await predict(zeroModel([]), ctx, { ...req, onStep: undefined });
    expect(steps).toEqual([0, 1, 2, 3, 4, 5, 6, 7, 8, 9]);
    expect(calls).toEqual(Array(10).fill(6));
    expect(Array.from(a.motion)).toEqual(Array.from(b.motion));
    const c = await predict(zeroModel([]), ctx, { ...req, seed: 6, onStep: undefined });
    expect(maxAbsDiff(a.motion, c.motion)).toBeGreaterThan(1e-3);
  });
  it('reproduces the observation (up to the last step\'s noise and the L-truncation) with an oracle net', async () => {
    // eps that points every sample at x0* = the padded observation's spectrum (passed in as cond)
    const oracle: NoiseModel = {
      async eps(x, t, cond) {
        const out = new Float32Array(x.length);
        const LC = ctx.L * ctx.C;
        for (let i = 0; i < x.length; i++) {
          const ab = ctx.alphaBar[t[Math.floor(i / LC)]];
          out[i] = (x[i] - Math.sqrt(ab) * cond[i]) / Math.sqrt(1 - ab);
        }
        return out;
      },
    };
    const r = await predict(oracle, ctx, { windows: [{ observed }], mode: 'predict', samples: 4, steps: 20, seed: 2 });
    const target = dctInverse(ctx.dct, buildProblem(ctx, { observed }, 'predict', undefined).cond, ctx.C);
    for (let k = 0; k < 4; k++) {
      const got = r.motion.subarray(k * ctx.N * ctx.C, (k + 1) * ctx.N * ctx.C);
      // the known branch at t_prev = 0 carries noise of std sqrt(1 - alpha_bar[0]) = 0.0064
      expect(maxAbsDiff(got, target)).toBeLessThan(0.03);
      let mean = 0;
      for (let i = 0; i < got.length; i++) mean += Math.abs(got[i] - target[i]) / got.length;
      expect(mean).toBeLessThan(0.006);
    }
  });
  it('splits large batches when maxBatch is set', async () => {
    const calls: number[] = [];
    await predict(zeroModel(calls), ctx, { windows: [{ observed }], mode: 'predict', samples: 5, steps: 5, seed: 1, maxBatch: 2 });
    expect(calls).toEqual(Array(5).fill([2, 2, 1]).flat());
  });
  it('stops on abort with an AbortError and no more model calls', async () => {
    const ac = new AbortController();
    const calls: number[] = [];
    const p = predict(zeroModel(calls), ctx, { windows: [{ observed }], mode: 'predict', samples: 2, steps: 20, seed: 1, signal: ac.signal, onStep: (s) => { if (s.step === 2) ac.abort(); } });
    await expect(p).rejects.toMatchObject({ name: 'AbortError' });
    expect(calls.length).toBe(3);
  });
  it('rejects a model that returns the wrong size', async () => {
    const bad: NoiseModel = { async eps() { return new Float32Array(3); } };
    await expect(predict(bad, ctx, { windows: [{ observed }], mode: 'predict', samples: 1, steps: 5, seed: 1 })).rejects.toThrow(/returned 3 values/);
  });
  it('draws conditioning per window with probability mod_test', () => {
    const d = condDraws(3, 2000, 0.5);
    const frac = d.reduce((s, v) => s + v, 0) / d.length;
    expect(frac).toBeGreaterThan(0.45);
    expect(frac).toBeLessThan(0.55);
    expect(condDraws(3, 10, 1)).toEqual(Array(10).fill(1));
  });
  it('cond_per sample conditions round(p K) samples of every window, spread evenly, as export/predict.py does', async () => {
    expect(condSamples(10, 0.5)).toEqual([1, 0, 1, 0, 1, 0, 1, 0, 1, 0]);
    expect(condSamples(10, 0.8)).toEqual([1, 1, 0, 1, 1, 1, 1, 0, 1, 1]);   // export.predict.cond_samples(10, 0.8)
    expect(condSamples(10, 0.3)).toEqual([0, 1, 0, 0, 1, 0, 0, 0, 1, 0]);
    expect(condSamples(5, 1)).toEqual([1, 1, 1, 1, 1]);
    expect(condSamples(5, 0)).toEqual([0, 0, 0, 0, 0]);
    expect(condSamples(1, 0.5)).toEqual([1]);
    for (const K of [1, 7, 10, 50]) for (const p of [0.1, 0.25, 0.5, 0.7, 0.9]) expect(condSamples(K, p).reduce((a, b) => a + b, 0)).toBe(Math.floor(p * K + 0.5));
    // the network sees that pattern in cond_mask, for each window; the result says which samples were conditioned
    const masks: number[][] = [];
    const spy: NoiseModel = { async eps(x, _t, _c, m, B) { masks.push(Array.from(m as ArrayLike<number>).slice(0, B)); return new Float32Array(x.length); } };
    const res = await predict(spy, { ...ctx, manifest: { ...ctx.manifest, mod_test: 0.5, cond_per: 'sample' } }, { windows: [{ observed }, { observed }], mode: 'predict', samples: 4, steps: 5, seed: 2 });
    expect(masks.length).toBe(5);
    for (const m of masks) expect(m).toEqual([1, 0, 1, 0, 1, 0, 1, 0]);
    expect(res.condSamples).toEqual([1, 0, 1, 0]);
    expect(res.condUsed).toEqual([1, 1]);
    // per window (the default): every sample of a window shares its draw
    masks.length = 0;
    const win = await predict(spy, { ...ctx, manifest: { ...ctx.manifest, mod_test: 0.5 } }, { windows: [{ observed }, { observed }, { observed }], mode: 'predict', samples: 2, steps: 5, seed: 2 });
    expect(win.condSamples).toBeNull();
    expect(masks[0]).toEqual(win.condUsed.flatMap((u) => [u, u]));
  });
  it('sample() validates its inputs', async () => {
    const p = buildProblem(ctx, { observed }, 'predict', undefined);
    const base = { model: zeroModel([]), dct: ctx.dct, C: ctx.C, alphaBar: ctx.alphaBar, problems: [p], samples: 2, grid: timeGrid(10, ctx.alphaBar), step: stepFunction('ddim'), noise: seededNoise(1) };
    await expect(sample({ ...base, condMask: [1] })).rejects.toThrow(/condMask/);
    await expect(sample({ ...base, condMask: [1, 1], grid: { t: [1, 11], prev: [0] } })).rejects.toThrow(RangeError);
    await expect(sample({ ...base, condMask: [1, 1], samples: 0 })).rejects.toThrow(/samples/);
    expect(() => stepFunction('euler' as never)).toThrow(/unknown sampler/);
    await expect(predict(zeroModel([]), ctx, { windows: [{ observed }], mode: 'predict', samples: 1, steps: 7, seed: 1 })).rejects.toThrow(RangeError);
  });
});
