/** Effects around models: the model list, loading one (manifest, worker session), the default model. */
import { parseManifest } from '../src/manifest';
import { type App, errorText } from './app';
import { Cancelled } from './engine';
import { cancelJob } from './jobs';
import { useDefaultSource } from './observation';
import { CLOSED_EDITOR, CLOSED_TEACH, type ModelEntry } from './state';

export async function readModelIndex(baseUrl: string): Promise<ModelEntry[]> {
  const url = new URL('models/index.json', baseUrl);
  const fallback = [{ id: 'h36m-web', manifestUrl: new URL('models/h36m-web.json', baseUrl).href, label: 'Human3.6M', isDefault: true }];
  let raw: unknown;
  try {
    const res = await fetch(url);
    if (!res.ok) return fallback;
    raw = await res.json();
  } catch {
    return fallback;
  }
  const list = Array.isArray(raw) ? raw : (raw as { models?: unknown[] })?.models;
  if (!Array.isArray(list) || !list.length) return fallback;
  const out: ModelEntry[] = [];
  for (const e of list as Record<string, unknown>[]) {
    if (typeof e?.id !== 'string' || typeof e?.manifest !== 'string') continue;
    out.push({ id: e.id, manifestUrl: new URL(e.manifest, url).href, label: typeof e.label === 'string' ? e.label : e.id, isDefault: e.default === true });
  }
  return out.length ? out : fallback;
}

/** An explicit WASM thread count from ?threads=N; absent, the worker picks it from the cores (src/ort.ts wasmThreads). */
function threadsParam(params: URLSearchParams): number | undefined {
  const n = Number(params.get('threads'));
  return Number.isInteger(n) && n > 0 ? n : undefined;
}

async function fetchManifest(entry: ModelEntry) {
  let res: Response;
  try {
    res = await fetch(entry.manifestUrl);
  } catch (e) {
    throw new Error(`could not download the manifest ${entry.manifestUrl}: ${errorText(e)}`);
  }
  if (!res.ok) throw new Error(`could not download the manifest ${entry.manifestUrl}: HTTP ${res.status}`);
  let json: unknown;
  try {
    json = await res.json();
  } catch (e) {
    throw new Error(`the manifest of ${entry.label} is not valid JSON (${errorText(e)})`);
  }
  return parseManifest(json, entry.id);
}

/**
 * Load a model. `keepSource`: keep the observation and settings when the skeleton is the same (the backend
 * changed); `skipSource`: leave the observation to the caller (a share link restores its own).
 */
export async function loadModel(app: App, id: string, opts: { keepSource?: boolean; skipSource?: boolean } = {}): Promise<boolean> {
  const { store } = app;
  const s = store.get();
  const entry = s.models.find((m) => m.id === id);
  if (!entry) return false;
  cancelJob(app, 'predict'); // a traced run is cancelled once the new model is in (its answer restores the status)
  const prevStatus = s.status === 'loading' ? 'ready' : s.status;
  const hadModel = !!s.manifest;
  store.set({ status: 'loading', modelError: null, loading: { phase: 'manifest', loaded: 0, total: 0, label: entry.label } });
  try {
    const manifest = await fetchManifest(entry);
    const ready = await app.engine.load(
      {
        modelUrl: new URL(manifest.onnx, entry.manifestUrl).href,
        manifest,
        ortBase: new URL('ort/', app.baseUrl).href,
        wantWebGPU: store.get().wantWebGPU,
        warmupBatch: store.get().settings.samples,
        cores: navigator.hardwareConcurrency || 1,
        threads: threadsParam(app.params),
      },
      (l) => store.set({ loading: { phase: l.phase, loaded: l.loaded, total: l.total, label: entry.label } }),
    );
    const prev = store.get().manifest;
    const sameSkeleton = prev && prev.joints.join() === manifest.joints.join() && prev.t_his === manifest.t_his && prev.t_pred === manifest.t_pred && prev.fps === manifest.fps;
    const keep = !!(sameSkeleton && opts.keepSource);
    store.set((st) => ({
      manifest,
      modelId: id,
      loading: null,
      backend: { name: ready.backend, reason: ready.reason, threads: ready.threads, fromCache: ready.fromCache, loadMs: ready.loadMs },
      settings: keep ? st.settings : { ...st.settings, steps: manifest.default_steps, sampler: manifest.default_sampler, grid: manifest.default_grid ?? 'uniform', switchFrames: Math.min(manifest.switch_frames, manifest.t_pred), parts: [], reference: 'gt' },
      status: keep && st.track?.samples ? 'done' : 'ready',
      // a remembered file, pose or link belongs to its skeleton: another skeleton drops them
      recent: sameSkeleton ? st.recent : { file: null, pose: null, link: null },
    }));
    if (!Number.isFinite(app.marks.modelLoaded)) {
      performance.mark('model-loaded');
      app.marks.modelLoaded = performance.now();
    }
    if (!(keep && store.get().source)) {
      app.exampleCache.clear();
      cancelJob(app, 'teach');
      store.set({ target: null, editor: CLOSED_EDITOR, selected: null, teach: CLOSED_TEACH });
      if (!opts.skipSource) await useDefaultSource(app);
    }
    return true;
  } catch (e) {
    if (e instanceof Cancelled) return false;
    // the previous model (if any) keeps working: the worker swaps only after a successful load
    store.set({ loading: null, modelError: errorText(e), status: hadModel ? prevStatus : 'error', modelId: store.get().modelId });
    return false;
  }
}

/** The model named by ?model=, else the index's default, else the first. */
export async function useDefaultModel(app: App): Promise<void> {
  const { models } = app.get();
  const wantId = app.params.get('model');
  const chosen = models.find((m) => m.id === wantId) ?? models.find((m) => m.isDefault) ?? models[0];
  if (chosen) await loadModel(app, chosen.id);
}
