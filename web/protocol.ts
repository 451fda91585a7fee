/**
 * Messages between the page and the inference worker (web/worker.ts).
 * In: `{type: 'load' | 'predict' | 'cancel'}`. Out: `{status: ...}`.
 * Motions travel as transferred typed arrays.
 */
import type { Manifest } from '../src/manifest';
import type { RigidMode } from '../src/rigid';
import type { SamplingConfig } from '../src/sampling';
import type { Trace } from '../src/trace';

export interface LoadMessage {
  type: 'load';
  /** Absolute URL of the .onnx file. */
  modelUrl: string;
  manifest: Manifest;
  /** Absolute URL of the folder holding onnxruntime's .mjs/.wasm files. */
  ortBase: string;
  wantWebGPU: boolean;
  /** Samples of the warm-up's predictions (the default sample count). */
  warmupBatch: number;
  /** Logical cores of the machine (default: the worker's navigator.hardwareConcurrency); src/ort.ts `wasmThreads` picks the thread count from it. */
  cores?: number;
  /** An explicit WASM thread count (?threads=N), instead of the measured table. */
  threads?: number;
}

export interface PredictWindow {
  /** Model space [H][C]. */
  observed: Float64Array;
  /** Switch: [M][C]. */
  target?: Float64Array;
  /** Control: [N][C]. */
  reference?: Float64Array;
}

export interface PredictMessage extends SamplingConfig {
  type: 'predict';
  id: number;
  window: PredictWindow;
  /** Record every sampler step (the teaching view): at most this many steps, evenly spread, the last included. */
  trace?: { maxSteps: number };
  /** Where the bones are held at the observed lengths (src/rigid.ts); absent: the manifest's. */
  rigid?: RigidMode;
}

export interface CancelMessage {
  type: 'cancel';
  id: number;
}

/**
 * Sent once when the worker starts, before the page knows which model it loads: the worker starts the
 * WebAssembly runtime meanwhile (the plain build's .wasm read from the app cache, the thread pool), so
 * that a load then only makes its session. The same fields as a load's.
 */
export interface PrepareMessage {
  type: 'prepare';
  ortBase: string;
  wantWebGPU: boolean;
  cores?: number;
  threads?: number;
}

export type WorkerIn = LoadMessage | PredictMessage | CancelMessage | PrepareMessage;

export interface LoadingOut {
  status: 'loading';
  phase: 'download' | 'cache' | 'verify' | 'session';
  loaded: number;
  /** 0 when unknown. */
  total: number;
}

export interface ReadyOut {
  status: 'ready';
  backend: string;
  reason: string;
  threads: number;
  fromCache: boolean;
  loadMs: number;
}

export interface ProgressOut {
  status: 'progress';
  id: number;
  step: number;
  steps: number;
}

export interface DoneOut {
  status: 'done';
  id: number;
  /** [K][N][C] model space. */
  motion: Float64Array;
  /** [K][L][C] final DCT spectra (all that a sample is: motion = D^-1[:, :L] spectra). */
  spectra: Float64Array;
  samples: number;
  ms: number;
  condUsed: number[];
  /** cond_per 'sample': per sample, 1 if conditioned; else null. */
  condSamples: number[] | null;
  /** The rigid mode the samples were made with. */
  rigid: RigidMode;
  /** Control: the held parts of `motion` are the reference itself from frame H on. */
  heldExact: boolean;
  /** Only for a request with `trace`. */
  trace?: TraceOut;
}

/** The recorded steps of one traced sampling (src/trace.ts), B = K rows (one window). */
export type TraceOut = Trace;

export interface CancelledOut {
  status: 'cancelled';
  id: number;
}

export interface ErrorOut {
  status: 'error';
  /** Which request failed: 'load' or a prediction id. */
  during: 'load' | 'predict';
  id?: number;
  message: string;
}

export type WorkerOut = LoadingOut | ReadyOut | ProgressOut | DoneOut | CancelledOut | ErrorOut;
