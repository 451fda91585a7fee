/**
 * The one module that owns onnxruntime. It takes the runtime as a parameter
 * (onnxruntime-web in the browser and in Node, onnxruntime-node in Node), checks
 * the model bytes against the manifest, picks execution providers by feature
 * detection, and adapts the session to the sampler's NoiseModel.
 */
import type * as OrtTypes from 'onnxruntime-web';
import type { Manifest } from './manifest';
import type { NoiseModel } from './sampler';

/** The part of onnxruntime's API this adapter uses (web and node agree on it). */
export interface OrtRuntime {
  InferenceSession: { create(bytes: Uint8Array, options?: OrtTypes.InferenceSession.SessionOptions): Promise<OrtTypes.InferenceSession> };
  Tensor: typeof OrtTypes.Tensor;
  env?: { logLevel?: string; wasm?: { numThreads?: number; proxy?: boolean; wasmPaths?: unknown; wasmBinary?: ArrayBufferLike | Uint8Array } };
}

export class ModelError extends Error {
  constructor(message: string) {
    super(message);
    this.name = 'ModelError';
  }
}

export type Backend = 'wasm' | 'webgpu' | 'cpu';

export interface BackendChoice {
  backend: Backend;
  executionProviders: string[];
  threads: number;
  /** Why this backend (shown in the UI), e.g. why WebGPU is not used. */
  reason: string;
}

export interface Environment {
  wantWebGPU: boolean;
  hasWebGPU: boolean;
  /** navigator.gpu.requestAdapter() resolved to an adapter. */
  hasAdapter?: boolean;
  crossOriginIsolated: boolean;
  hardwareConcurrency: number;
  /** An explicit WASM thread count (the page's ?threads=N), instead of `wasmThreads(hardwareConcurrency)`. */
  threads?: number;
}

/**
 * WASM threads for a machine with `cores` logical cores, from measurements (docs/performance.md,
 * "Threads"). onnxruntime-web fixes its thread pool when it first starts in a worker, so the count
 * cannot be probed and then changed at load: it comes from this table. On 2 cores (measured: the
 * built app, click to drawn, default prediction) 1 thread is as fast as 2 or up to 2.4x faster,
 * because the page's drawing and the GPU process need the other core; beyond 2 cores (not measured
 * here) it is onnxruntime-web's own default, half the cores, at most 4. `?threads=N` overrides it.
 */
export function wasmThreads(cores: number): number {
  const n = Number.isFinite(cores) && cores >= 1 ? Math.floor(cores) : 1;
  if (n <= 2) return 1;
  return Math.min(4, Math.ceil(n / 2));
}

/** Pure: which providers and how many WASM threads. */
export function chooseBackend(env: Environment): BackendChoice {
  const asked = env.threads !== undefined && Number.isInteger(env.threads) && env.threads >= 1 ? Math.min(16, env.threads) : null;
  const threads = env.crossOriginIsolated ? asked ?? wasmThreads(env.hardwareConcurrency || 1) : 1;
  const wasmWhy = env.crossOriginIsolated
    ? `WebAssembly, ${threads} thread${threads > 1 ? 's' : ''}`
    : 'WebAssembly, 1 thread (the page is not cross-origin isolated, so no shared memory)';
  if (env.wantWebGPU) {
    if (!env.hasWebGPU) return { backend: 'wasm', executionProviders: ['wasm'], threads, reason: `WebGPU is not available in this browser; using ${wasmWhy}` };
    if (env.hasAdapter === false) return { backend: 'wasm', executionProviders: ['wasm'], threads, reason: `WebGPU has no adapter here (no GPU or blocked); using ${wasmWhy}` };
    return { backend: 'webgpu', executionProviders: ['webgpu', 'wasm'], threads, reason: 'WebGPU' };
  }
  return { backend: 'wasm', executionProviders: ['wasm'], threads, reason: wasmWhy };
}

export async function sha256Hex(bytes: Uint8Array): Promise<string> {
  const digest = await globalThis.crypto.subtle.digest('SHA-256', bytes as unknown as ArrayBuffer);
  return Array.from(new Uint8Array(digest), (b) => b.toString(16).padStart(2, '0')).join('');
}

/** Throws ModelError unless the bytes are the manifest's model. */
export async function verifyModelBytes(bytes: Uint8Array, manifest: Manifest): Promise<void> {
  if (bytes.byteLength !== manifest.bytes) {
    throw new ModelError(`model file ${manifest.onnx} has ${bytes.byteLength} bytes, the manifest says ${manifest.bytes} (wrong or damaged file)`);
  }
  const h = await sha256Hex(bytes);
  if (h !== manifest.sha256) throw new ModelError(`model file ${manifest.onnx} does not match the manifest's sha256 (got ${h.slice(0, 12)}..., expected ${manifest.sha256.slice(0, 12)}...)`);
}

const INPUTS = ['x_t', 't', 'cond', 'cond_mask'];

export interface OrtNoiseModel extends NoiseModel {
  readonly backend: BackendChoice;
  release(): Promise<void>;
}

export async function createNoiseModel(ort: OrtRuntime, bytes: Uint8Array, manifest: Manifest, choice: BackendChoice, opts: { skipVerify?: boolean } = {}): Promise<OrtNoiseModel> {
  if (!opts.skipVerify) await verifyModelBytes(bytes, manifest);
  if (ort.env?.wasm && choice.backend !== 'cpu') ort.env.wasm.numThreads = choice.threads;
  let session: OrtTypes.InferenceSession;
  try {
    session = await ort.InferenceSession.create(bytes, {
      executionProviders: choice.executionProviders as OrtTypes.InferenceSession.ExecutionProviderConfig[],
      graphOptimizationLevel: 'all',
      logSeverityLevel: 3, // errors only: the WebGPU EP warns through console.error otherwise
      ...(choice.backend === 'cpu' ? { intraOpNumThreads: choice.threads } : {}),
    });
  } catch (e) {
    throw new ModelError(`model file ${manifest.onnx} could not be loaded by onnxruntime: ${e instanceof Error ? e.message : String(e)}`);
  }
  const missing = INPUTS.filter((n) => !session.inputNames.includes(n));
  if (missing.length || !session.outputNames.includes('eps')) {
    await session.release();
    throw new ModelError(`model file ${manifest.onnx} does not follow the contract: inputs ${session.inputNames.join(', ')} / outputs ${session.outputNames.join(', ')} (expected inputs ${INPUTS.join(', ')} and output eps)`);
  }
  const { n_pre: L, channels: C } = manifest;
  return {
    backend: choice,
    async eps(x, t, cond, condMask, B) {
      const feeds = {
        x_t: new ort.Tensor('float32', x, [B, L, C]),
        t: new ort.Tensor('int64', BigInt64Array.from(t, (v) => BigInt(v)), [B]),
        cond: new ort.Tensor('float32', cond, [B, L, C]),
        cond_mask: new ort.Tensor('float32', condMask, [B]),
      };
      const out = await session.run(feeds);
      const eps = out.eps;
      const data = (eps.location === 'gpu-buffer' ? await eps.getData(true) : eps.data) as Float32Array;
      return data;
    },
    release: () => session.release(),
  };
}

/** A whole ONNX model of 65 bytes: y = Identity(x), float [1] (opset 13). */
const IDENTITY_ONNX = 'CAg6NwoQCgF4EgF5IghJZGVudGl0eRIBZ1oPCgF4EgoKCAgBEgQKAggBYg8KAXkSCgoICAESBAoCCAFCBAoAEA0=';

export function identityModel(): Uint8Array {
  return Uint8Array.from(atob(IDENTITY_ONNX), (c) => c.charCodeAt(0));
}

/**
 * Starts onnxruntime before any model is known: one session of a 65-byte identity model (created, run,
 * released) makes it compile its WebAssembly and start its thread pool with `choice`'s threads, which the
 * first real session otherwise waits for. Returns y of x = [1.5] (1.5 when the runtime works).
 */
export async function startRuntime(ort: OrtRuntime, choice: BackendChoice): Promise<number> {
  if (ort.env?.wasm && choice.backend !== 'cpu') ort.env.wasm.numThreads = choice.threads;
  const s = await ort.InferenceSession.create(identityModel(), {
    executionProviders: choice.executionProviders as OrtTypes.InferenceSession.ExecutionProviderConfig[],
    logSeverityLevel: 3,
    ...(choice.backend === 'cpu' ? { intraOpNumThreads: choice.threads } : {}),
  });
  try {
    const out = await s.run({ x: new ort.Tensor('float32', new Float32Array([1.5]), [1]) });
    return (out.y.data as Float32Array)[0];
  } finally {
    await s.release();
  }
}

/** onnxruntime-web's settings for this app: its .wasm files from `wasmPaths`, no proxy worker (the caller is one), errors only. */
export function configureWebRuntime(ort: OrtRuntime, wasmPaths: string): void {
  if (!ort.env) return;
  if (ort.env.wasm) {
    ort.env.wasm.wasmPaths = wasmPaths;
    ort.env.wasm.proxy = false;
  }
  ort.env.logLevel = 'error';
}

type GpuNavigator = { gpu?: { requestAdapter(): Promise<unknown> }; hardwareConcurrency: number };

/** Feature detection for `chooseBackend`: WebGPU, its adapter (asked only when WebGPU is wanted), isolation, cores; `threads`: an explicit count. */
export async function probeEnvironment(nav: GpuNavigator, wantWebGPU: boolean, crossOriginIsolated: boolean, cores?: number, threads?: number): Promise<Environment> {
  const gpu = nav.gpu;
  let hasAdapter: boolean | undefined;
  if (wantWebGPU && gpu) {
    try {
      hasAdapter = (await gpu.requestAdapter()) != null;
    } catch {
      hasAdapter = false;
    }
  }
  return { wantWebGPU, hasWebGPU: !!gpu, hasAdapter, crossOriginIsolated, hardwareConcurrency: cores ?? nav.hardwareConcurrency, ...(threads !== undefined ? { threads } : {}) };
}

function messageOf(e: unknown): string {
  return e instanceof Error ? e.message : String(e);
}

/**
 * The noise model on the best backend for `env`: WebGPU when chosen, and WebAssembly when WebGPU fails to
 * start (the reason then says why). The bytes must already be verified (or pass `verify`).
 */
export async function openNoiseModel(ort: OrtRuntime, bytes: Uint8Array, manifest: Manifest, env: Environment, opts: { verify?: boolean } = {}): Promise<OrtNoiseModel> {
  if (opts.verify) await verifyModelBytes(bytes, manifest);
  const choice = chooseBackend(env);
  try {
    return await createNoiseModel(ort, bytes, manifest, choice, { skipVerify: true });
  } catch (e) {
    if (choice.backend !== 'webgpu') throw e;
    const wasm = chooseBackend({ ...env, wantWebGPU: false, hasWebGPU: false });
    const fallback = { ...wasm, reason: `WebGPU failed to start (${messageOf(e).slice(0, 160)}); using ${wasm.reason}` };
    return createNoiseModel(ort, bytes, manifest, fallback, { skipVerify: true });
  }
}
