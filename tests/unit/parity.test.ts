/**
 * Replays the Python sampling traces (injected noise, tests/fixtures/traces) through
 * the TypeScript sampler and onnxruntime-web (WASM), step by step, for DDIM and
 * DPM-Solver++ in all three modes; and the end-to-end trace of the CLI's path (below).
 */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { beforeAll, describe, expect, it } from 'vitest';
import * as ort from 'onnxruntime-web';
import { createNoiseModel, type OrtNoiseModel } from '../../src/ort';
import { buildProblem, modelContext, predict, type ModelContext } from '../../src/predict';
import { sample, stepFunction, type StepInfo } from '../../src/sampler';
import { timeGrid } from '../../src/schedule';
import { clipRadius } from '../../src/x0clip';
import { type RigidMode, boneDeviations, observedLengths, projectRigidRows, rigidAtEnd, rigidOnX0 } from '../../src/rigid';
import { observedWindows, worldSamples } from '../../src/windows';
import { FIXTURES, loadTrace, maxAbsDiff, tinyBytes, tinyManifest } from './fixtures';

const TOL = 1e-4;
let model: OrtNoiseModel;
let ctx: ModelContext;

beforeAll(async () => {
  const m = tinyManifest();
  ctx = modelContext(m);
  model = await createNoiseModel(ort as never, tinyBytes(), m, { backend: 'wasm', executionProviders: ['wasm'], threads: 1, reason: 'test' });
});

/** The one list of traces (export/fixtures.py TRACES), as the fixture script wrote it. */
const cases: string[] = JSON.parse(readFileSync(join(FIXTURES, 'traces', 'index.json'), 'utf8'));

it('replays every trace the fixture script lists', () => {
  expect(cases.length).toBeGreaterThanOrEqual(16);
});

describe.each(cases)('trace %s', (name) => {
  it('matches the Python reference at every step (eps, x0, known, unknown, sample)', async () => {
    const tr = loadTrace(name);
    const A = tr.arrays;
    const { L, C, N } = ctx;
    const K = tr.samples;
    const LC = L * C;
    const problem = buildProblem(ctx, { observed: A.observation.data, target: A.target?.data, reference: A.reference?.data }, tr.mode, tr.parts);
    // the inputs the TypeScript side builds equal the ones Python built
    expect(maxAbsDiff(problem.maskTime!, A.mask.data)).toBe(0);
    expect(maxAbsDiff(problem.cond, A.cond.data)).toBeLessThan(TOL); // float32 (Python) vs float64 DCT
    if (A.late_mask) expect(maxAbsDiff(problem.lateMaskTime!, A.late_mask.data)).toBe(0);
    expect(Array.from(A.cond_mask.data)).toContain(0); // one sample runs unconditioned
    const steps: StepInfo[] = [];
    const clip = tr.x0_clip === undefined ? undefined : clipRadius(ctx.manifest.parents, ctx.manifest.bone_lengths!, tr.x0_clip);
    const opts = {
      model, dct: ctx.dct, C, alphaBar: ctx.alphaBar, problems: [problem], samples: K,
      grid: timeGrid(tr.steps, ctx.alphaBar, tr.grid), condMask: A.cond_mask.data, lateT: tr.late_t, trace: true,
      noise: { initial: () => A.x_T.data, step: (n: number) => A.noise.data.subarray(n * K * LC, (n + 1) * K * LC) },
    };
    const mode: RigidMode = tr.rigid ?? 'off';
    const lengths = [observedLengths(A.observation.data, ctx.H, ctx.manifest.parents)];
    const rigid = rigidOnX0(mode) ? { parents: ctx.manifest.parents, lengths } : undefined;
    const res = await sample({ ...opts, step: stepFunction(tr.sampler), clipRadius: clip, rigid, onStep: (s) => { steps.push(s); } });
    if (rigidAtEnd(mode)) {
      projectRigidRows(res.motion, K, K, N, ctx.manifest.parents, lengths, [problem.maskTime]);
      // frames with no joint held: every bone at its observed length
      const free = Array.from({ length: N }, (_, f) => f).filter((f) => A.mask.data.subarray(f * C, (f + 1) * C).every((v) => v === 0));
      expect(free.length).toBeGreaterThan(10);
      for (let k = 0; k < K; k++) for (const f of free) expect(Math.max(...boneDeviations(res.motion, (k * N + f) * C, 1, ctx.manifest.parents, lengths[0]))).toBeLessThan(1e-9);
    }
    if (rigid) {
      // the projection acted: without it the same noise gives another sample
      const free = await sample({ ...opts, step: stepFunction(tr.sampler), clipRadius: clip, trace: false });
      expect(maxAbsDiff(free.motion, res.motion)).toBeGreaterThan(1e-2);
    } else if (clip) {
      // the clip acted: without it the same noise gives another sample
      const free = await sample({ ...opts, step: stepFunction(tr.sampler), trace: false });
      expect(maxAbsDiff(free.motion, res.motion)).toBeGreaterThan(1e-2);
    }
    expect(steps.map((s) => s.t)).toEqual(tr.timesteps);
    let worst = 0;
    for (let n = 0; n < tr.steps; n++) {
      const at = (a: Float32Array, per: number) => a.subarray(n * K * per, (n + 1) * K * per);
      for (const [key, per] of [['eps', LC], ['x0', LC], ['x', LC], ['known', N * C], ['unknown', N * C]] as const) {
        const err = maxAbsDiff(steps[n][key]!, at(A[key].data, per));
        worst = Math.max(worst, err);
        expect(err, `${key} at step ${n}`).toBeLessThan(TOL);
      }
    }
    expect(maxAbsDiff(res.motion, A.final_motion.data)).toBeLessThan(TOL);
    // the trace is not trivially matched: samples moved far from their start
    expect(maxAbsDiff(res.y, A.x_T.data)).toBeGreaterThan(0.5);
    expect(worst).toBeLessThan(TOL);
  });
});

/**
 * End-to-end parity (trace e2e-cli): the CLI's whole path from a raw clip of world positions (export/fixtures.py
 * `e2e_trace`): windowing, completion inputs, the seeded noise streams and the per-window
 * conditioning draws of src/rng.ts (ported draw for draw in Python), DDIM on the signal grid with
 * DCT-completion, and world samples out with the root held where each observation ends. Nothing
 * is injected: the TS side starts from the seed, as the CLI does.
 */
describe('trace e2e-cli', () => {
  it('the raw clip through the CLI path gives the Python reference world samples', async () => {
    const tr = loadTrace('e2e-cli') as ReturnType<typeof loadTrace> & { starts: number[]; seed: number; mod_test: number; cond_used: number[] };
    const clip = tr.arrays.clip.data;
    const expected = tr.arrays.world_samples.data;
    const K = tr.samples;
    const { N, J } = ctx;
    const run = (seed: number) => predict(model, ctx, {
      windows: observedWindows(ctx, clip, tr.starts), mode: 'predict', samples: K, steps: tr.steps,
      sampler: 'ddim', grid: tr.grid, seed, modTest: tr.mod_test,
    });
    const res = await run(tr.seed);
    expect(res.condUsed).toEqual(tr.cond_used);               // one window conditioned, one not
    const got = new Float32Array(tr.starts.length * K * N * J * 3);
    tr.starts.forEach((s, w) => got.set(worldSamples(ctx, res.motion, clip, s, w, K), w * K * N * J * 3));
    expect(maxAbsDiff(got, expected)).toBeLessThan(1e-4);
    // world samples: the root joint sits where each observation ends, for every frame
    tr.starts.forEach((s, w) => {
      const r = (s + ctx.H - 1) * J * 3;
      for (const f of [0, N - 1]) for (let d = 0; d < 3; d++) expect(got[(w * K * N + f) * J * 3 + d]).toBeCloseTo(clip[r + d], 6);
    });
    // the trace is not matched trivially: another seed gives other samples
    const other = await run(tr.seed + 1);
    const got2 = new Float32Array(got.length);
    tr.starts.forEach((s, w) => got2.set(worldSamples(ctx, other.motion, clip, s, w, K), w * K * N * J * 3));
    expect(maxAbsDiff(got2, expected)).toBeGreaterThan(0.05);
  });
});
