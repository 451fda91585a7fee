/**
 * The prediction JSON that the CLI writes and the app exports:
 * {model, fps, t_his, t_pred, joints, parents, mode, sampler, steps, grid, x0_clip?, rigid?, seed,
 *  samples_per_window, windows: [{start, observed, samples, conditioned, conditioned_samples?, ground_truth?}]},
 * world positions in metres, z up, samples with their root held at the last observed root.
 */
import { modelDims } from './dims';
import type { SamplingConfig } from './sampling';
import type { Manifest } from './manifest';
import type { RigidMode } from './rigid';
import { nested } from './motion-json';

export interface PredictionWindow {
  start: number;
  /** [H][J][3] world positions, flat, at `observedOffset`. */
  observed: ArrayLike<number>;
  observedOffset?: number;
  /** [K][N][J][3] world positions, flat, at `samplesOffset`. */
  samples: ArrayLike<number>;
  samplesOffset?: number;
  conditioned: boolean;
  /** cond_per 'sample': per sample, 1 if it was conditioned (written as the indices `conditioned_samples`). */
  conditionedSamples?: number[] | null;
  /** [t_pred][J][3] world positions, flat, at `groundTruthOffset`, when the source continues. */
  groundTruth?: ArrayLike<number>;
  groundTruthOffset?: number;
}

/** The sampling config of the file (its parts are in the windows' masks, not recorded), K per window, and the x0 clipping. */
export interface PredictionMeta extends Omit<SamplingConfig, 'parts' | 'samples'> {
  /** Pose-space x0 clipping margin used, or null when the sampler ran without it; absent: not recorded. */
  x0Clip?: number | null;
  /** Where the bones were held at the observed lengths (rigid.ts); absent: not recorded. */
  rigid?: RigidMode;
  samplesPerWindow: number;
}

export function predictionJson(m: Manifest, meta: PredictionMeta, windows: PredictionWindow[]): Record<string, unknown> {
  const { J, H, N } = modelDims(m), K = meta.samplesPerWindow;
  return {
    model: m.id, fps: m.fps, t_his: H, t_pred: m.t_pred, joints: m.joints, parents: m.parents,
    mode: meta.mode, sampler: meta.sampler, steps: meta.steps, grid: meta.grid, ...(meta.x0Clip !== undefined ? { x0_clip: meta.x0Clip } : {}), ...(meta.rigid !== undefined ? { rigid: meta.rigid } : {}), seed: meta.seed, samples_per_window: K,
    windows: windows.map((w) => {
      const out: Record<string, unknown> = {
        start: w.start,
        observed: nested(w.observed, H, J, w.observedOffset ?? 0),
        samples: Array.from({ length: K }, (_, k) => nested(w.samples, N, J, (w.samplesOffset ?? 0) + k * N * J * 3)),
        conditioned: w.conditioned,
      };
      if (w.conditionedSamples) out.conditioned_samples = w.conditionedSamples.flatMap((u, k) => (u === 1 ? [k] : []));
      if (w.groundTruth) out.ground_truth = nested(w.groundTruth, m.t_pred, J, w.groundTruthOffset ?? 0);
      return out;
    }),
  };
}
