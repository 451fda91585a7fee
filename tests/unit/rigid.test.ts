/** Rigid skeletons (src/rigid.ts): the projection, its spectral form, and predict()'s use of it. */
import { describe, expect, it } from 'vitest';
import { dctForward, dctInverse, makeDct } from '../../src/dct';
import { parseManifest } from '../../src/manifest';
import { modelContext, motionOfSpectra, predict } from '../../src/predict';
import { boneDeviations, observedLengths, projectRigid, projectRigidSpectra } from '../../src/rigid';
import type { NoiseModel } from '../../src/sampler';
import { Rng } from '../../src/rng';
import { maxAbsDiff, tinyManifest } from './fixtures';

// root, hip, knee, foot, spine, head (model space: joints 1..5 relative to the root)
const PARENTS = [-1, 0, 1, 2, 0, 4];
const LEN = [0, 0.1, 0.4, 0.4, 0.2, 0.3];
const C = 15;

function bone(m: ArrayLike<number>, base: number, j: number): number[] {
  const at = (k: number, d: number) => (k === 0 ? 0 : m[base + 3 * (k - 1) + d]);
  return [0, 1, 2].map((d) => at(j, d) - at(PARENTS[j], d));
}
const unit = (v: number[]) => v.map((x) => x / Math.hypot(...v));

/** A pose with the given bone lengths and random directions, then every joint jittered by up to `noise` metres. */
function pose(rng: Rng, lengths: number[], noise: number): Float64Array {
  const p = new Float64Array(C);
  const at = (k: number, d: number) => (k === 0 ? 0 : p[3 * (k - 1) + d]);
  for (let j = 1; j < PARENTS.length; j++) {
    const d = unit([rng.normal(), rng.normal(), rng.normal()]);
    for (let c = 0; c < 3; c++) p[3 * (j - 1) + c] = at(PARENTS[j], c) + lengths[j] * d[c];
  }
  return p.map((v) => v + noise * (2 * rng.uniform() - 1));
}

describe('rigid projection', () => {
  it('measures the observed skeleton as each bone mean length', () => {
    const rng = new Rng(1);
    const frames = [pose(rng, LEN, 0), pose(rng, LEN.map((l) => 1.1 * l), 0)];
    const obs = new Float64Array(2 * C);
    frames.forEach((f, i) => obs.set(f, i * C));
    const got = observedLengths(obs, 2, PARENTS);
    LEN.forEach((l, j) => expect(got[j]).toBeCloseTo(1.05 * l, 12));
    expect(() => observedLengths(obs, 3, PARENTS)).toThrow(/3 frames of 15 channels/);
    expect(() => observedLengths(obs, 2, [-1, 2, 0, 1, 0, 4])).toThrow(/joint 1 has parent 2/);
  });

  it('keeps every bone direction, sets its length, and is idempotent', () => {
    const rng = new Rng(2);
    const F = 20;
    const m = new Float64Array(F * C + 7);               // an offset: frames start at 7
    for (let f = 0; f < F; f++) m.set(pose(rng, LEN.map((l) => l * (0.5 + rng.uniform())), 0.05), 7 + f * C);
    const before = m.slice();
    projectRigid(m, 7, F, PARENTS, LEN);
    expect(Array.from(m.subarray(0, 7))).toEqual(Array.from(before.subarray(0, 7)));
    for (let f = 0; f < F; f++) {
      for (let j = 1; j < PARENTS.length; j++) {
        const b = bone(m, 7 + f * C, j), a = bone(before, 7 + f * C, j);
        expect(Math.hypot(...b)).toBeCloseTo(LEN[j], 12);
        unit(b).forEach((v, d) => expect(v).toBeCloseTo(unit(a)[d], 12));
      }
    }
    expect(Math.max(...boneDeviations(m, 7, F, PARENTS, LEN))).toBeLessThan(1e-12);
    expect(Math.max(...boneDeviations(before, 7, F, PARENTS, LEN))).toBeGreaterThan(0.2);
    const again = m.slice();
    projectRigid(again, 7, F, PARENTS, LEN);
    for (let i = 0; i < m.length; i++) expect(again[i]).toBeCloseTo(m[i], 13);
  });

  it('points a zero-length bone up and measures bones of length 0 as NaN', () => {
    const m = new Float64Array(C);                        // every joint on the root
    projectRigid(m, 0, 1, PARENTS, LEN);
    expect(Array.from(m.subarray(0, 3))).toEqual([0, 0, 0.1]);
    expect(Array.from(m.subarray(6, 9)).map((v) => +v.toFixed(12))).toEqual([0, 0, 0.9]);
    const dev = boneDeviations(m, 0, 1, PARENTS, [0, 0, 0.4, 0.4, 0.2, 0.3]);
    expect(Number.isNaN(dev[0])).toBe(true);
    expect(() => projectRigid(m, 0, 1, PARENTS, [0, 1])).toThrow(/6 entries/);
  });

  it('projects spectra as the poses they stand for (all coefficients kept: exactly)', () => {
    const N = 12, dct = makeDct(N, N), rng = new Rng(3);
    const m = new Float64Array(2 * N * C);
    for (let f = 0; f < 2 * N; f++) m.set(pose(rng, LEN, 0.08), f * C);
    const y = dctForward(dct, m, C, 2);
    const lengths = [LEN, LEN.map((l) => 2 * l)];
    projectRigidSpectra(dct, y, C, 2, 1, PARENTS, lengths);
    const back = dctInverse(dct, y, C, 2);
    const want = m.slice();
    projectRigid(want, 0, N, PARENTS, lengths[0]);
    projectRigid(want, N * C, N, PARENTS, lengths[1]);
    expect(maxAbsDiff(back, want)).toBeLessThan(1e-10);
  });
});

/** A stand-in network: eps a fixed random linear map of x, so samples come out non-rigid. */
function fakeModel(seed: number): NoiseModel {
  return {
    async eps(x, _t, _c, _m, B) {
      const rng = new Rng(seed);
      const w = Float32Array.from({ length: 64 }, () => 0.6 * rng.normal());
      return Float32Array.from(x, (v, i) => 0.3 * v + w[i % 64] * x[(i * 7 + 3) % x.length] / Math.max(1, B));
    },
  };
}

describe('predict with a rigid mode', () => {
  const base = tinyManifest();
  const rng = new Rng(4);
  const ctx = modelContext(base);
  const obs = new Float64Array(ctx.H * ctx.C);
  const p0 = pose17(rng);
  for (let f = 0; f < ctx.H; f++) obs.set(p0.map((v, i) => v + 0.01 * Math.sin(f / 3 + i)), f * ctx.C);
  const req = { windows: [{ observed: obs }], mode: 'predict' as const, samples: 3, steps: 6, seed: 5, grid: 'signal' as const };

  function pose17(r: Rng): Float64Array {
    const p = new Float64Array(48);
    const par = base.parents;
    const at = (k: number, d: number) => (k === 0 ? 0 : p[3 * (k - 1) + d]);
    for (let j = 1; j < 17; j++) {
      const d = unit([r.normal(), r.normal(), r.normal()]);
      for (let c = 0; c < 3; c++) p[3 * (j - 1) + c] = at(par[j], c) + (0.1 + 0.2 * r.uniform()) * d[c];
    }
    return p;
  }
  /** The largest bone deviation over the predicted frames of the 3 samples. */
  const worst = (motion: Float64Array, lengths: Float64Array) => {
    let w = 0;
    for (let k = 0; k < 3; k++) w = Math.max(w, ...boneDeviations(motion, (k * ctx.N + ctx.H) * ctx.C, ctx.N - ctx.H, base.parents, lengths));
    return w;
  };

  it('end: the samples have the observed bone lengths, the spectra are the unprojected ones, and a link decodes to the same motion', async () => {
    const lengths = observedLengths(obs, ctx.H, base.parents);
    const off = await predict(fakeModel(1), ctx, { ...req, rigid: 'off' });
    const end = await predict(fakeModel(1), ctx, { ...req, rigid: 'end' });
    expect([off.rigid, end.rigid]).toEqual(['off', 'end']);
    expect(worst(off.motion, lengths)).toBeGreaterThan(0.05);
    expect(worst(end.motion, lengths)).toBeLessThan(1e-9);
    expect(Array.from(end.spectra)).toEqual(Array.from(off.spectra));        // the same sampling run
    const decoded = motionOfSpectra(ctx, end.spectra, 3, { observed: obs }, 'predict', undefined, 'end');
    expect(maxAbsDiff(decoded, end.motion)).toBeLessThan(1e-12);
    const plain = motionOfSpectra(ctx, off.spectra, 3, { observed: obs }, 'predict', undefined, 'off');
    expect(maxAbsDiff(plain, off.motion)).toBeLessThan(1e-12);
  });

  it('x0 changes the sampling run; both is x0 then end; the manifest sets the default', async () => {
    const lengths = observedLengths(obs, ctx.H, base.parents);
    const off = await predict(fakeModel(1), ctx, { ...req, rigid: 'off' });
    const x0 = await predict(fakeModel(1), ctx, { ...req, rigid: 'x0' });
    const both = await predict(fakeModel(1), ctx, { ...req, rigid: 'both' });
    expect(Math.max(...x0.spectra.map((v, i) => Math.abs(v - off.spectra[i])))).toBeGreaterThan(1e-3);
    expect(Array.from(both.spectra)).toEqual(Array.from(x0.spectra));
    expect(worst(both.motion, lengths)).toBeLessThan(1e-9);
    expect(worst(x0.motion, lengths)).toBeLessThan(worst(off.motion, lengths));  // x0 projection alone: closer, not exact
    const withDefault = modelContext(parseManifest({ ...base, rigid: 'both' }, 'tiny.json'));
    const def = await predict(fakeModel(1), withDefault, req);
    expect(def.rigid).toBe('both');
    expect(Array.from(def.motion)).toEqual(Array.from(both.motion));
    expect((await predict(fakeModel(1), ctx, req)).rigid).toBe('off');          // no rigid field: off
  });

  it('control: the held parts stay on the reference exactly; the observation is kept as sampled', async () => {
    const reference = new Float64Array(ctx.N * ctx.C);
    for (let f = 0; f < ctx.N; f++) reference.set(obs.subarray(((f % ctx.H) * ctx.C), (f % ctx.H + 1) * ctx.C), f * ctx.C);
    const w = { observed: obs, reference };
    const creq = { ...req, windows: [w], mode: 'control' as const, parts: ['left_arm'] };
    const off = await predict(fakeModel(2), ctx, { ...creq, rigid: 'off' });
    const end = await predict(fakeModel(2), ctx, { ...creq, rigid: 'end' });
    const held = base.groups.left_arm;
    let moved = 0, heldDiff = 0;
    for (let k = 0; k < 3; k++) {
      for (let f = 0; f < ctx.N; f++) {
        const o = (k * ctx.N + f) * ctx.C;
        for (let j = 0; j < ctx.C / 3; j++) {
          for (let d = 0; d < 3; d++) {
            const diff = Math.abs(end.motion[o + 3 * j + d] - off.motion[o + 3 * j + d]);
            if (held.includes(j) || f < ctx.H) heldDiff = Math.max(heldDiff, diff);
            else moved = Math.max(moved, diff);
          }
        }
      }
    }
    expect(heldDiff).toBe(0);               // held joints and observed frames: untouched
    expect(moved).toBeGreaterThan(1e-3);    // the free joints were projected
    // the held parts are the reference itself from frame H on (holdParts), in both modes; before H the samples' own
    const plainOff = dctInverse(ctx.dct, off.spectra, ctx.C, 3);
    let fromRef = 0, spanOff = 0, before = 0;
    for (let k = 0; k < 3; k++) for (let f = 0; f < ctx.N; f++) for (const j of held) for (let d = 0; d < 3; d++) {
      const i = (k * ctx.N + f) * ctx.C + 3 * j + d, r = reference[f * ctx.C + 3 * j + d];
      if (f >= ctx.H) {
        fromRef = Math.max(fromRef, Math.abs(end.motion[i] - r), Math.abs(off.motion[i] - r));
        spanOff = Math.max(spanOff, Math.abs(plainOff[i] - r));
      } else before = Math.max(before, Math.abs(off.motion[i] - plainOff[i]));
    }
    expect(fromRef).toBe(0);
    expect(before).toBe(0);
    expect(spanOff).toBeGreaterThan(1e-3);  // this reference is not in the DCT's span: the spectra alone miss it
    // a link made before heldExact decodes to the spectra's held parts, as it was sampled then
    const legacy = motionOfSpectra(ctx, off.spectra, 3, w, 'control', ['left_arm'], 'off');
    expect(maxAbsDiff(legacy, plainOff)).toBe(0);
    expect(end.heldExact).toBe(true);
    const decoded = motionOfSpectra(ctx, end.spectra, 3, w, 'control', ['left_arm'], 'end', end.heldExact);
    expect(maxAbsDiff(decoded, end.motion)).toBeLessThan(1e-12);
  });

  it('a manifest with an unknown rigid mode is refused with the field named', () => {
    expect(() => parseManifest({ ...base, rigid: 'sometimes' }, 'm.json')).toThrow(/field "rigid" must be one of off, end, x0, both, got "sometimes"/);
  });
});
