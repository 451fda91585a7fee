/**
 * Downloads of the samples on screen: the CLI's prediction JSON (one window)
 * and BVH files of the model's skeleton (src/bvh writeBvh). Pure builders plus
 * one DOM helper that saves a Blob through a temporary <a download>, and the
 * two export effects.
 */
import { createMotion, writeBvh } from '../src/bvh';
import type { Manifest } from '../src/manifest';
import { predictionJson as buildPredictionJson } from '../src/prediction-json';
import { samplingConfig } from '../src/sampling';
import { type App, errorText } from './app';
import type { AppState } from './state';

/** The samples on screen in the CLI's output format (src/prediction-json.ts), one window. */
export function predictionJson(s: AppState): Record<string, unknown> | string {
  const m = s.manifest, t = s.track, sm = t?.samples;
  if (!m || !t || !sm) return 'Predict first: the export holds the samples on screen.';
  const H = t.H, N = t.N, S = t.J * 3;
  const src = s.source;
  // the window's first frame in the source (continued tracks count the continued frames too)
  const start = (src?.start ?? 0) + (t.T - t.H);
  // the real continuation, as the CLI writes it: the source's frames (its root moving)
  const gt = src && t.continued === 0 && src.kind !== 'link' && src.start + N <= src.frames;
  return buildPredictionJson(m, { ...samplingConfig(sm), samplesPerWindow: sm.K }, [{
    start, observed: t.history, observedOffset: (t.T - H) * S, samples: sm.world, conditioned: sm.conditioned, conditionedSamples: sm.conditionedSamples,
    ...(gt ? { groundTruth: src.data, groundTruthOffset: (src.start + H) * S } : {}),
  }]);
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

/** Save text or bytes as a file: a Blob URL on a temporary <a download>, revoked afterwards. */
export function download(name: string, data: string | BlobPart, type: string): void {
  const url = URL.createObjectURL(new Blob([data], { type }));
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

/** Download the samples on screen as prediction JSON. */
export function exportJson(app: App): void {
  const s = app.get();
  const out = predictionJson(s);
  if (typeof out === 'string') return void app.store.set({ predictError: out });
  download(`${fileStem(s)}.json`, JSON.stringify(out), 'application/json');
}

/** Download the highlighted (or first) sample as BVH. */
export function exportBvh(app: App): void {
  const s = app.get();
  const k = s.selected ?? 0;
  try {
    const out = sampleBvh(s, k);
    if (typeof out !== 'string') return void app.store.set({ predictError: out.error });
    download(`${fileStem(s)}-sample${k + 1}.bvh`, out, 'text/plain');
  } catch (e) {
    app.store.set({ predictError: `BVH export failed: ${errorText(e)}` });
  }
}
