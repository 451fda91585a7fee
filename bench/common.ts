/** Shared by the Node and browser benchmarks: time one prediction, split into network and the rest. */
import type { Manifest } from '../src/manifest';
import { parseMotionJson } from '../src/motion-json';
import { toModelSpace } from '../src/pose';
import { WARM_UP_CALLS, modelContext, predict } from '../src/predict';
import type { NoiseModel, SamplerKind } from '../src/sampler';
import type { SamplingConfig } from '../src/sampling';
import type { GridKind } from '../src/schedule';

export interface BenchRow {
  runtime: string;
  sampler: SamplerKind;
  grid?: GridKind;
  K: number;
  steps: number;
  total_ms: number;
  per_step_ms: number;
  net_ms: number;
  outside_share: number;
  /** The model of the row when it is not the run's main one (`npm run bench -- --student`). */
  model?: string;
}

/** A benchmarked sampling config (one window, predict mode): K samples, steps, sampler, grid (default uniform). */
export type BenchConfig = Pick<SamplingConfig, 'samples' | 'steps' | 'sampler'> & Partial<Pick<SamplingConfig, 'grid'>>;

/** K in {1, 10, 50} x DDIM steps in {100, 20, 10}, plus the rows of the accuracy-vs-cost table (K = 10). */
export const CONFIGS: BenchConfig[] = [];
for (const samples of [1, 10, 50]) for (const steps of [100, 20, 10]) CONFIGS.push({ samples, steps, sampler: 'ddim' });
CONFIGS.push({ samples: 10, steps: 50, sampler: 'ddim' }, { samples: 10, steps: 5, sampler: 'ddim' });
for (const steps of [20, 10, 5]) CONFIGS.push({ samples: 10, steps, sampler: 'dpmpp' });
// the linear (trailing) grid allows step counts that do not divide T
for (const steps of [20, 15, 12, 10, 8]) CONFIGS.push({ samples: 10, steps, sampler: 'ddim', grid: 'linear' });
CONFIGS.push({ samples: 10, steps: 10, sampler: 'dpmpp', grid: 'linear' });
// the signal grid (even in sqrt(alpha_bar)), denser at high noise
for (const steps of [8, 6, 5, 4, 2, 1]) CONFIGS.push({ samples: 10, steps, sampler: 'ddim', grid: 'signal' });

export const configKey = (c: BenchConfig) =>
  `${c.samples}x${c.steps}${c.sampler === 'ddim' ? '' : c.sampler}${c.grid && c.grid !== 'uniform' ? c.grid.slice(0, 3) : ''}`;

/** The config key of a result row (rows name K as the Python reference prints it). */
export const rowKey = (r: BenchRow) => (r.model ? `${r.model} ` : '') + configKey({ ...r, samples: r.K });

/** `--configs 10x100,10x5dpmpp`: a subset by key (empty: all). */
export function selectConfigs(only: string | null | undefined): BenchConfig[] {
  if (!only) return CONFIGS;
  const keys = only.split(',');
  return CONFIGS.filter((c) => keys.includes(configKey(c)));
}

/** Which observation a run predicts from: the app's first example clip, or the synthetic one. */
export type ObservationKind = 'example' | 'synthetic';

/** The example the app opens with: the first of public/examples/<id>/index.json (src/cli/examples.ts CMU_CLIPS; a test checks it). */
export const DEFAULT_EXAMPLE = 'cmu-102_31.json';
/** Its path under public/ (a variant uses its base model's). */
export const examplePath = (m: Manifest) => `examples/${m.variant_of ?? m.id}/${DEFAULT_EXAMPLE}`;

/** The first H frames of an example clip (motion JSON text) in model space [H][C], as the app observes them. */
export function exampleObservation(m: Manifest, text: string): Float64Array {
  const clip = parseMotionJson(text, m.joints, examplePath(m));
  return toModelSpace(clip.data, m.t_his, m.joints.length, 0);
}

/**
 * A synthetic observation: every channel a slow sine (no data clip). Its joints are not at the skeleton's
 * distances from the root (most lie beyond their x0-clip radius), so the x0 clip works on every joint at
 * every step: the worst case for the time outside the network, not what a real clip costs.
 */
export function syntheticObservation(m: Manifest): Float64Array {
  const H = m.t_his, C = m.channels;
  const x = new Float64Array(H * C);
  for (let f = 0; f < H; f++) for (let c = 0; c < C; c++) x[f * C + c] = 0.2 * Math.sin(0.7 * c + 0.1 * f) + (c % 3 === 2 ? -0.3 : 0);
  return x;
}

/** Network calls of a row's warm-up at least: twice the app's (WARM_UP_CALLS); the teacher's two 8-step predictions. */
export const BENCH_WARM_UP_CALLS = 2 * WARM_UP_CALLS;

/** One row: the median over `reps` timed predictions (after a warm-up), so that a single slow run on a
 *  shared machine does not make the row; the network's share is that of the median run. */
export async function timePrediction(runtime: string, model: NoiseModel, m: Manifest, config: BenchConfig, reps = 5, observation?: Float64Array): Promise<BenchRow> {
  const { samples: K, steps, sampler, grid = 'uniform' } = config;
  let net = 0, calls = 0;
  const timed: NoiseModel = {
    async eps(x, t, c, cm, B) {
      calls++;
      const t0 = performance.now();
      const r = await model.eps(x, t, c, cm, B);
      net += performance.now() - t0;
      return r;
    },
  };
  const ctx = modelContext(m);
  const observed = observation ?? syntheticObservation(m);
  // warm-up (session kernels, allocations, the engine's optimised code): the config itself, at least twice
  // (with one 5-step warm-up the first row of a run came out up to 1.5x slow) and for at least
  // BENCH_WARM_UP_CALLS network calls (a 2-step student's two predictions, 4 calls, left its timed runs on
  // the engine's first code: 160 ms against 95 ms once warm, Node, 1 thread)
  for (let w = 0; w < 2 || (calls < BENCH_WARM_UP_CALLS && w < 64); w++) await predict(timed, ctx, { ...config, windows: [{ observed }], mode: 'predict', seed: 1 });
  const runs: { total: number; net: number }[] = [];
  for (let r = 0; r < reps; r++) {
    net = 0;
    const t0 = performance.now();
    await predict(timed, ctx, { ...config, windows: [{ observed }], mode: 'predict', seed: r });
    runs.push({ total: performance.now() - t0, net });
  }
  runs.sort((a, b) => a.total - b.total);
  const { total, net: netMs } = runs[Math.floor(runs.length / 2)];
  return { runtime, sampler, grid, K, steps, total_ms: total, per_step_ms: total / steps, net_ms: netMs, outside_share: (total - netMs) / total };
}
