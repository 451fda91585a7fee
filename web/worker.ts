/// <reference lib="webworker" />
/**
 * The inference worker: owns onnxruntime, the model session and the sampler.
 * The page never runs the network. One prediction at a time; a new request or
 * a cancel aborts the running one between steps.
 */
import { ModelError, type OrtNoiseModel, type OrtRuntime, chooseBackend, configureWebRuntime, openNoiseModel, probeEnvironment, startRuntime, verifyModelBytes } from '../src/ort';
import type { Manifest } from '../src/manifest';
import { type ModelContext, modelContext, predict, warmUpPrediction } from '../src/predict';
import { samplingConfig } from '../src/sampling';
import { traceBuffers, traceRecorder } from '../src/trace';
import type { LoadMessage, PredictMessage, PrepareMessage, WorkerIn, WorkerOut } from './protocol';
import { CACHE_PREFIX, SHA_HEADER } from './sw-core';

declare const self: DedicatedWorkerGlobalScope;

/**
 * onnxruntime-web, handed to src/ort.ts (which owns its settings, sessions and backend choice). Two builds,
 * each imported on first use: the plain WebAssembly one (a 14 MB .wasm) for the WASM backend, and the WebGPU one
 * (its 27 MB .wasm is built with asyncify, which also makes its WASM kernels slower) only when WebGPU is chosen.
 */
const runtimes: { wasm?: Promise<OrtRuntime>; webgpu?: Promise<OrtRuntime> } = {};
function runtimeFor(backend: 'wasm' | 'webgpu'): Promise<OrtRuntime> {
  if (backend === 'webgpu') return (runtimes.webgpu ??= import('onnxruntime-web/webgpu') as unknown as Promise<OrtRuntime>);
  return (runtimes.wasm ??= import('onnxruntime-web/wasm') as unknown as Promise<OrtRuntime>);
}

/**
 * The plain build's .wasm from the service worker's app cache, read here directly: through the service
 * worker (as onnxruntime fetches it) the 14 MB take 0.2-1.1 s on a warm reload here, from Cache Storage
 * about 50 ms, and compiling the bytes is faster than streaming them in. Only a copy stored with this
 * build's sha256 (the service worker verified its bytes); else null, and onnxruntime fetches it itself.
 */
async function cachedWasm(ortBase: string): Promise<Uint8Array | null> {
  try {
    if (typeof caches === 'undefined') return null;
    const url = new URL(__HUMANMAC_ORT_WASM__.file, ortBase).href;
    for (const name of await caches.keys()) {
      if (!name.startsWith(CACHE_PREFIX)) continue;
      const hit = await (await caches.open(name)).match(url);
      if (hit && hit.headers.get(SHA_HEADER) === __HUMANMAC_ORT_WASM__.sha256) return new Uint8Array(await hit.arrayBuffer());
    }
  } catch {
    /* storage unavailable: onnxruntime fetches the file */
  }
  return null;
}

/** The runtime for a backend, configured; the WASM build gets its .wasm bytes from the app cache when they are there. */
const configured: { wasm?: Promise<OrtRuntime> } = {};
function runtimeReady(backend: 'wasm' | 'webgpu', ortBase: string): Promise<OrtRuntime> {
  if (backend === 'webgpu') {
    return runtimeFor('webgpu').then((rt) => {
      configureWebRuntime(rt, ortBase);
      return rt;
    });
  }
  return (configured.wasm ??= runtimeFor('wasm').then(async (rt) => {
    configureWebRuntime(rt, ortBase);
    const bytes = await cachedWasm(ortBase);
    if (bytes && rt.env?.wasm) rt.env.wasm.wasmBinary = bytes;
    return rt;
  }));
}

/** The runtime started ahead of the first load (`prepare`); settled (never rejected) once done or failed. */
let prepared: Promise<void> = Promise.resolve();

/** What this worker's browser offers, for the settings a prepare or load message carries. */
function environment(msg: Pick<PrepareMessage, 'wantWebGPU' | 'cores' | 'threads'>): ReturnType<typeof probeEnvironment> {
  return probeEnvironment(self.navigator as Navigator & { gpu?: { requestAdapter(): Promise<unknown> } }, msg.wantWebGPU, self.crossOriginIsolated, msg.cores, msg.threads);
}

function prepare(msg: PrepareMessage): void {
  prepared = (async () => {
    const env = await environment(msg);
    const choice = chooseBackend(env);
    if (choice.backend !== 'wasm') return; // WebGPU starts with its model
    await startRuntime(await runtimeReady('wasm', msg.ortBase), choice);
  })().catch(() => undefined); // the load reports what is wrong
}

const CACHE_NAME = 'humanmac-models-v1';

let model: OrtNoiseModel | null = null;
let ctx: ModelContext | null = null;
let running: { id: number; ctrl: AbortController } | null = null;
/** The current model's warm-up (resolved once done; it never rejects). */
let warming: Promise<void> = Promise.resolve();
/** Ends the warm-up under way (a prediction asked for, or another model loaded). */
let warmStop: AbortController | null = null;
let loadToken = 0;

function post(msg: WorkerOut, transfer: Transferable[] = []): void {
  self.postMessage(msg, transfer);
}

function errorText(e: unknown): string {
  if (e instanceof Error) return e.message;
  if (typeof e === 'string') return e;
  try {
    return JSON.stringify(e);
  } catch {
    return String(e);
  }
}

/** Let queued messages (cancel) in between sampler steps: a macrotask without setTimeout's clamping. */
const channel = new MessageChannel();
const waiting: (() => void)[] = [];
channel.port1.onmessage = () => waiting.shift()?.();
function yieldToEvents(): Promise<void> {
  return new Promise((r) => {
    waiting.push(r);
    channel.port2.postMessage(0);
  });
}

async function readWithProgress(res: Response, expected: number, onProgress: (loaded: number, total: number) => void): Promise<Uint8Array> {
  const total = Number(res.headers.get('Content-Length')) || expected || 0;
  if (!res.body) {
    const buf = new Uint8Array(await res.arrayBuffer());
    onProgress(buf.byteLength, buf.byteLength);
    return buf;
  }
  const reader = res.body.getReader();
  let out = new Uint8Array(Math.max(total, 1 << 20));
  let loaded = 0;
  let last = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    if (loaded + value.byteLength > out.byteLength) {
      const bigger = new Uint8Array(Math.max(out.byteLength * 2, loaded + value.byteLength));
      bigger.set(out.subarray(0, loaded));
      out = bigger;
    }
    out.set(value, loaded);
    loaded += value.byteLength;
    const now = performance.now();
    if (now - last > 50) {
      last = now;
      onProgress(loaded, total);
    }
  }
  onProgress(loaded, total || loaded);
  return loaded === out.byteLength ? out : out.slice(0, loaded);
}

async function openCache(): Promise<Cache | null> {
  try {
    if (typeof caches === 'undefined') return null;
    return await caches.open(CACHE_NAME);
  } catch {
    return null; // e.g. an opaque origin or storage disabled
  }
}

/** Model bytes: from Cache Storage when there (keyed by sha256), else downloaded, verified and cached. */
async function fetchModel(url: string, manifest: Manifest, token: number): Promise<{ bytes: Uint8Array; fromCache: boolean }> {
  const cache = await openCache();
  const key = new URL(url);
  key.searchParams.set('sha256', manifest.sha256);
  if (cache) {
    try {
      const hit = await cache.match(key.href);
      if (hit) {
        post({ status: 'loading', phase: 'cache', loaded: 0, total: manifest.bytes });
        const bytes = new Uint8Array(await hit.arrayBuffer());
        try {
          await verifyModelBytes(bytes, manifest);
          return { bytes, fromCache: true };
        } catch {
          await cache.delete(key.href); // damaged entry: download again
        }
      }
    } catch {
      /* fall through to the network */
    }
  }
  let res: Response;
  try {
    res = await fetch(url);
  } catch (e) {
    throw new ModelError(`could not download ${manifest.onnx}: ${errorText(e)}`);
  }
  if (!res.ok) throw new ModelError(`could not download ${manifest.onnx}: HTTP ${res.status} ${res.statusText}`);
  const bytes = await readWithProgress(res, manifest.bytes, (loaded, total) => {
    if (token === loadToken) post({ status: 'loading', phase: 'download', loaded, total });
  });
  post({ status: 'loading', phase: 'verify', loaded: bytes.byteLength, total: bytes.byteLength });
  await verifyModelBytes(bytes, manifest);
  if (cache) {
    try {
      await cache.put(key.href, new Response(bytes.slice().buffer, { headers: { 'Content-Type': 'application/octet-stream' } }));
    } catch {
      /* quota: run without the cache */
    }
  }
  return { bytes, fromCache: false };
}

async function load(msg: LoadMessage): Promise<void> {
  const token = ++loadToken;
  running?.ctrl.abort();
  const t0 = performance.now();
  const manifest = msg.manifest;
  post({ status: 'loading', phase: 'download', loaded: 0, total: manifest.bytes });
  const { bytes, fromCache } = await fetchModel(msg.modelUrl, manifest, token);
  if (token !== loadToken) return;
  const env = await environment(msg);
  post({ status: 'loading', phase: 'session', loaded: bytes.byteLength, total: bytes.byteLength });
  await prepared;
  const runtime = await runtimeReady(chooseBackend(env).backend === 'webgpu' ? 'webgpu' : 'wasm', msg.ortBase);
  const m = await openNoiseModel(runtime, bytes, manifest, env);
  const choice = m.backend;
  if (token !== loadToken) {
    await m.release();
    return;
  }
  const newCtx = modelContext(manifest);
  // one network call at batch 1: a file that loads but does not run as the contract says fails here,
  // and the previous model keeps working
  const { L, C } = newCtx;
  const probe = await m.eps(new Float32Array(L * C), new Int32Array([1]), new Float32Array(L * C), new Float32Array([1]), 1).catch(async (e) => {
    await m.release();
    throw new ModelError(`model file ${manifest.onnx} could not run: ${errorText(e)}`);
  });
  if (probe.length !== L * C || !probe.every(Number.isFinite)) {
    await m.release();
    throw new ModelError(`model file ${manifest.onnx} gives ${probe.length} outputs for one row (expected ${L * C} finite values)`);
  }
  if (token !== loadToken) {
    await m.release();
    return;
  }
  // swap now: a failed load leaves the previous model working
  const old = model;
  const oldWarm = warming;
  warmStop?.abort();
  model = m;
  ctx = newCtx;
  // ready as soon as the session runs; the warm-up (whole predictions at the default batch and steps, at
  // least WARM_UP_CALLS network calls, so that the first one a user asks for runs as fast as the later ones;
  // one network call left it about 2x slower) follows at once, yielding to the message queue after each
  // network call; a prediction asked for meanwhile ends it there and then starts
  post({ status: 'ready', backend: choice.backend, reason: choice.reason, threads: choice.threads, fromCache, loadMs: performance.now() - t0 });
  const stop = new AbortController();
  warmStop = stop;
  warming = warmUpPrediction(m, newCtx, msg.warmupBatch, { signal: stop.signal, onStep: yieldToEvents }).then(() => undefined, () => undefined);
  if (old) {
    await oldWarm;
    await old.release().catch(() => undefined);
  }
}

async function run(msg: PredictMessage): Promise<void> {
  if (!model || !ctx) {
    post({ status: 'error', during: 'predict', id: msg.id, message: 'the model is not loaded yet' });
    return;
  }
  running?.ctrl.abort();
  const ctrl = new AbortController();
  const job = { id: msg.id, ctrl };
  running = job;
  const t0 = performance.now();
  // end the warm-up under way, and any that a model loaded meanwhile starts, before the prediction runs
  for (let w = warming; ; w = warming) {
    warmStop?.abort();
    await w;
    if (w === warming) break;
  }
  if (ctrl.signal.aborted) {
    post({ status: 'cancelled', id: msg.id });
    if (running === job) running = null;
    return;
  }
  const { N, L, C } = ctx;
  const rec = msg.trace ? traceRecorder({ steps: msg.steps, maxSteps: msg.trace.maxSteps, B: msg.samples, L, N, C }) : null;
  try {
    const res = await predict(model, ctx, {
      ...samplingConfig(msg),
      windows: [msg.window],
      rigid: msg.rigid,
      signal: ctrl.signal,
      trace: !!rec,
      onStep: async (info) => {
        rec?.record(info);
        post({ status: 'progress', id: msg.id, step: info.step + 1, steps: info.steps });
        await yieldToEvents();
      },
    });
    const { motion, spectra } = res;
    const transfer: Transferable[] = [motion.buffer, spectra.buffer];
    const trace = rec?.finish(res.problems[0], ctx.manifest.late_t);
    if (trace) transfer.push(...(traceBuffers(trace) as ArrayBuffer[]));
    post({ status: 'done', id: msg.id, motion, spectra, samples: msg.samples, ms: performance.now() - t0, condUsed: res.condUsed, condSamples: res.condSamples, rigid: res.rigid, heldExact: res.heldExact, trace }, transfer);
  } catch (e) {
    if (ctrl.signal.aborted) post({ status: 'cancelled', id: msg.id });
    else post({ status: 'error', during: 'predict', id: msg.id, message: errorText(e) });
  } finally {
    if (running === job) running = null;
  }
}

self.onmessage = (e: MessageEvent<WorkerIn>) => {
  const msg = e.data;
  switch (msg.type) {
    case 'load':
      load(msg).catch((err) => post({ status: 'error', during: 'load', message: errorText(err) }));
      break;
    case 'predict':
      void run(msg);
      break;
    case 'prepare':
      prepare(msg);
      break;
    case 'cancel':
      if (running && running.id === msg.id) running.ctrl.abort();
      break;
  }
};

self.addEventListener('unhandledrejection', (e) => {
  e.preventDefault();
  post({ status: 'error', during: 'predict', message: errorText(e.reason) });
});
