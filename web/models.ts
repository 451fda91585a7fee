/** Effects around models: the model list (with each file's size and accuracy), loading one (manifest, worker session), the default model. */
import { softwareAdapter, softwareWarning } from '../src/adapter';
import { type Manifest, parseManifest } from '../src/manifest';
import { modelFacts, referenceOf } from '../src/model-facts';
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
export function threadsParam(params: URLSearchParams): number | undefined {
  const n = Number(params.get('threads'));
  return Number.isInteger(n) && n > 0 ? n : undefined;
}

type GpuLike = { requestAdapter(): Promise<{ info?: Record<string, unknown>; isFallbackAdapter?: boolean } | null> };

/** The software renderer WebGPU runs on here (src/adapter.ts), or null (a GPU, or no WebGPU). */
async function softwareGpu(): Promise<string | null> {
  const gpu = (navigator as Navigator & { gpu?: GpuLike }).gpu;
  if (!gpu) return null;
  try {
    const a = await gpu.requestAdapter();
    return a ? softwareAdapter(a.info, a.isFallbackAdapter) : null;
  } catch {
    return null;
  }
}

/** The backend line: the worker's reason, with a warning when WebGPU runs on a software adapter. */
async function backendOf(ready: { backend: string; reason: string; threads: number; fromCache: boolean; loadMs: number }) {
  const soft = ready.backend === 'webgpu' ? await softwareGpu() : null;
  return { name: ready.backend, reason: soft ? `${ready.reason} · ⚠ ${softwareWarning(soft)}` : ready.reason, threads: ready.threads, fromCache: ready.fromCache, loadMs: ready.loadMs };
}

/** The manifest the worker's session was made from (null until a load succeeds). */
let inWorker: Manifest | null = null;

/** Manifests by URL, fetched once per page (a failed fetch is tried again next time). */
const manifests = new Map<string, Promise<Manifest>>();

export function manifestOf(entry: ModelEntry): Promise<Manifest> {
  let p = manifests.get(entry.manifestUrl);
  if (!p) {
    p = fetchManifest(entry);
    manifests.set(entry.manifestUrl, p);
    p.catch(() => manifests.delete(entry.manifestUrl));
  }
  return p;
}

/**
 * Adds to each model's label its file size and its ADE against the default
 * (src/model-facts.ts), read from the manifests; a manifest that does not
 * load leaves its label as the index gives it (loading that model says why).
 */
export async function describeModels(app: App): Promise<void> {
  const entries = app.get().models;
  const got = await Promise.all(entries.map((e) => manifestOf(e).then((m) => m, () => null)));
  const list = got.filter((m): m is Manifest => !!m);
  const defaultId = entries.find((e) => e.isDefault)?.id ?? entries[0]?.id ?? null;
  const refs = referenceOf(list, defaultId);
  const facts = new Map(list.map((m) => [m.id, modelFacts(m, refs.get(m.id)!, defaultId)]));
  // once per list: a list replaced meanwhile is left alone
  app.store.set((st) => (st.models === entries ? { models: entries.map((e) => (facts.has(e.id) ? { ...e, label: `${e.label} · ${facts.get(e.id)}` } : e)) } : {}));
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
 * changed); `skipSource`: leave the observation to the caller; `keepView`: the state already shows this
 * model's manifest with a view of its own (a share link's samples, drawn before the model loads): the
 * view and its settings stay, and the model loads behind it.
 */
export async function loadModel(app: App, id: string, opts: { keepSource?: boolean; skipSource?: boolean; keepView?: boolean } = {}): Promise<boolean> {
  const { store } = app;
  const s = store.get();
  const entry = s.models.find((m) => m.id === id);
  if (!entry) return false;
  cancelJob(app, 'predict'); // a traced run is cancelled once the new model is in (its answer restores the status)
  const prevStatus = s.status === 'loading' ? 'ready' : s.status;
  const hadModel = !!inWorker;
  store.set({ status: 'loading', modelError: null, loading: { phase: 'manifest', loaded: 0, total: 0, label: entry.label } });
  try {
    const manifest = await manifestOf(entry);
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
    const backend = await backendOf(ready);
    inWorker = manifest;
    if (opts.keepView && store.get().manifest === manifest) {
      // the view on screen (a link's) was made for this manifest: keep it and its settings
      store.set((st) => ({ modelId: id, loading: null, backend, status: st.track?.samples ? 'done' : 'ready' }));
      markLoaded(app);
      return true;
    }
    const prev = store.get().manifest;
    const sameSkeleton = prev && sameSkeletonAs(prev, manifest);
    const keep = !!(sameSkeleton && opts.keepSource);
    store.set((st) => ({
      manifest,
      modelId: id,
      loading: null,
      backend,
      settings: keep ? st.settings : { ...st.settings, steps: manifest.default_steps, sampler: manifest.default_sampler, grid: manifest.default_grid ?? 'uniform', switchFrames: Math.min(manifest.switch_frames, manifest.t_pred), parts: [], reference: 'gt' },
      status: keep && st.track?.samples ? 'done' : 'ready',
      // a remembered file, pose or link belongs to its skeleton: another skeleton drops them
      recent: sameSkeleton ? st.recent : { file: null, pose: null, link: null },
    }));
    markLoaded(app);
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

/** The manifest of the model the worker runs (null before the first successful load). */
export function workerManifest(): Manifest | null {
  return inWorker;
}

export function sameSkeletonAs(a: Manifest, b: Manifest): boolean {
  return a.joints.join() === b.joints.join() && a.t_his === b.t_his && a.t_pred === b.t_pred && a.fps === b.fps;
}

function markLoaded(app: App): void {
  if (Number.isFinite(app.marks.modelLoaded)) return;
  performance.mark('model-loaded');
  app.marks.modelLoaded = performance.now();
}

/** The model named by ?model=, else the index's default, else the first. */
export async function useDefaultModel(app: App): Promise<void> {
  const { models } = app.get();
  const wantId = app.params.get('model');
  const chosen = models.find((m) => m.id === wantId) ?? models.find((m) => m.isDefault) ?? models[0];
  if (chosen) await loadModel(app, chosen.id);
}
