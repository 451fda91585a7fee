/**
 * Downloads of the samples on screen: the CLI's prediction JSON (one window)
 * and BVH files of the model's skeleton (src/bvh writeBvh). Pure builders plus
 * one DOM helper that saves a Blob through a temporary <a download>.
 */
import { createMotion, writeBvh } from '../src/bvh';
import type { Manifest } from '../src/manifest';
import { nested } from '../src/motion-json';
import type { AppState } from './state';

/**
 * The CLI's output format (src/cli/main.ts): {model, fps, t_his, t_pred,
 * joints, parents, mode, sampler, steps, seed, samples_per_window, windows:
 * [{start, observed, samples, conditioned, ground_truth?}]}, world positions in
 * metres, z up, samples with their root held at the last observed root.
 * The field layout mirrors the CLI's (see the report: a shared builder in src/
 * would remove the duplication).
 */
export function predictionJson(s: AppState): Record<string, unknown> | string {
  const m = s.manifest, t = s.track, sm = t?.samples;
  if (!m || !t || !sm) return 'Predict first: the export holds the samples on screen.';
  const J = t.J, H = t.H, N = t.N, S = J * 3, F = m.t_pred;
  const src = s.source;
  // the window's first frame in the source (continued tracks count the continued frames too)
  const start = (src?.start ?? 0) + (t.T - t.H);
  const samples = Array.from({ length: sm.K }, (_, k) => nested(sm.world, N, J, k * N * S));
  const w: Record<string, unknown> = { start, observed: nested(t.history, H, J, (t.T - H) * S), samples, conditioned: sm.conditioned };
  // the real continuation, as the CLI writes it: the source's frames (its root moving)
  if (src && t.continued === 0 && src.kind !== 'link' && src.start + N <= src.frames) w.ground_truth = nested(src.data, F, J, (src.start + H) * S);
  return {
    model: m.id, fps: m.fps, t_his: H, t_pred: F, joints: m.joints, parents: m.parents,
    mode: sm.mode, sampler: sm.sampler, steps: sm.steps, seed: sm.seed, samples_per_window: sm.K,
    windows: [w],
  };
}

/** Sample k as BVH text: the model's skeleton, rotations solved from the positions, the model's fps. */
export function sampleBvh(s: AppState, k: number): string | { error: string } {
  const m = s.manifest as Manifest | null, t = s.track, sm = t?.samples;
  if (!m || !t || !sm) return { error: 'Predict first: the export holds the samples on screen.' };
  if (!(k >= 0 && k < sm.K)) return { error: `There is no sample #${k + 1}.` };
  const per = t.N * t.J * 3;
  const motion = createMotion(t.N, t.J, m.fps, sm.world.slice(k * per, (k + 1) * per));
  return writeBvh(motion, m);
}

export function fileStem(s: AppState): string {
  const sm = s.track?.samples;
  const safe = (x: string) => x.replace(/[^A-Za-z0-9._-]+/g, '_');
  return `humanmac-${safe(s.manifest?.id ?? 'model')}-${sm?.mode ?? 'predict'}-seed${sm?.seed ?? 0}`;
}

/** Save text as a file: a Blob URL on a temporary <a download>, revoked afterwards. */
export function download(name: string, text: string, type: string): void {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  a.rel = 'noopener';
  a.style.display = 'none';
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 30_000);
}
