/**
 * The app's state and a tiny store. No DOM, no three.js: the UI and the view
 * read it; actions change it through `store.set` and listeners re-render.
 *
 * Timeline model: `track.history` holds the frames that are fixed (the
 * observation, then any continued sample), `track.samples` the K candidate
 * futures of the last segment. Sample frame 0 lines up with history frame
 * T - H, so the timeline runs over T - H + N frames once samples exist.
 */
import type { Manifest } from '../src/manifest';
import type { RigidMode } from '../src/rigid';
import type { SamplingConfig } from '../src/sampling';
import type { SharedView } from '../src/share/codec';
import type { TeachTrace } from '../src/teach';
import type { PredictMessage } from './protocol';
import type { Errors } from './skeleton';

export type Status = 'loading' | 'ready' | 'sampling' | 'done' | 'error';
export type Layout = 'overlay' | 'grid' | 'end';

export interface ModelEntry {
  id: string;
  /** Absolute URL of the manifest. */
  manifestUrl: string;
  label: string;
  isDefault: boolean;
}

/** Where the observation comes from: positions at the model's fps and skeleton. */
export interface Source {
  kind: 'example' | 'rest' | 'bvh' | 'pose' | 'link';
  label: string;
  frames: number;
  /** [frames][J][3], world, metres, z up. */
  data: Float32Array;
  /** First frame of the observation window. */
  start: number;
  /** Notes from the importer (e.g. "resampled 120 -> 50 fps"). */
  note?: string;
}

/** The samples on screen and the config that made them (`samples` = K). */
export interface Samples extends SamplingConfig {
  K: number;
  /** [K][N][C] model space, observed frames included. */
  motion: Float64Array;
  /** [K][N][J][3] world, root held at track.root. */
  world: Float32Array;
  /** [K][L][C] final DCT spectra (what a share link stores). */
  spectra: Float64Array;
  /** 1 if the network's conditioning was used (mod_test draw). */
  conditioned: boolean;
  /** cond_per 'sample': per sample, 1 if conditioned; absent or null: all or none, as `conditioned` says. */
  conditionedSamples?: number[] | null;
  /** Where the samples came from: the model, or decoded from a share link. */
  origin: 'model' | 'link';
  /** How they were made rigid (src/rigid.ts); absent: not at all. */
  rigid?: RigidMode;
  /** Control: the held parts are the reference itself from frame H on (src/predict.ts holdParts); absent: within the DCT's span (links made before that). */
  heldExact?: boolean;
  ms: number;
  /** Switch: the target frames [M][C] used; control: the reference [N][C] used. */
  target?: Float64Array;
  reference?: Float64Array;
}

export interface Track {
  J: number;
  H: number;
  N: number;
  /** Root of the last observed frame: every prediction holds its root there. */
  root: [number, number, number];
  /** Lowest joint height of the observation (the floor). */
  floor: number;
  /** [T][J][3] world. */
  history: Float32Array;
  T: number;
  /** The first `observed` history frames come from the source, the rest from continued samples. */
  observed: number;
  /** The source's real continuation after the first window [G][J][3] world, and [G][C] model space: G = gtFrames frames, all F predicted ones when the clip is long enough, fewer when it ends sooner. */
  gt: Float32Array | null;
  gtModel: Float64Array | null;
  gtFrames: number;
  samples: Samples | null;
  errors: Errors | null;
  /** How many times a sample was continued. */
  continued: number;
}

/** The panel's settings: the sampling config (its grid set from the manifest's default_grid when a model loads), and the inputs of switch and control. */
export interface Settings extends SamplingConfig {
  switchFrames: number;
  /** Control reference: the ground-truth continuation, a sample index, or the reference a share link carried. */
  reference: 'gt' | 'link' | number;
  /** Hold every bone at the observed skeleton's length (the manifest's rigid mode, else 'end'); false: the paper's protocol. */
  rigid: boolean;
}

export interface Editor {
  open: boolean;
  /** [J][3] world (root at track.root). */
  pose: Float32Array | null;
  undo: Float32Array[];
  /** Joint being dragged, for highlighting. */
  active: number | null;
}

/** The share field: the link of `of` (the samples it was made from; stale once they change). */
export interface ShareState {
  url: string | null;
  bytes: number;
  of: Samples | null;
  note: string | null;
  error: string | null;
}

/** A view restored from a share link (for Re-sample and the link's control reference). */
export interface SharedInfo {
  view: SharedView;
  bytes: number;
}

/** One traced sampling for the teaching view (sample 0 of K is shown). */
export interface TeachData extends TeachTrace, SamplingConfig {
  J: number;
  /** The root the skeletons stand at. */
  root: [number, number, number];
  /** Target frames (switch), for the captions. */
  targetFrames: number;
}

export interface TeachState {
  open: boolean;
  busy: boolean;
  error: string | null;
  data: TeachData | null;
  /** Index into data's recorded steps. */
  step: number;
  playing: boolean;
}

/** What a job asks the worker for (the message without its type and id). */
export type JobRequest = Omit<PredictMessage, 'type' | 'id'>;

/**
 * The one sampling job in flight: a prediction (its samples replace the track's) or a
 * traced run for the teaching view. Answers for any other id are dropped.
 */
export interface Job {
  id: number;
  kind: 'predict' | 'teach';
  /** How it samples. */
  config: SamplingConfig;
  /** A copy of the observation sent, model space [H][C]. */
  observed: Float64Array;
  /** The track it predicts for: if the observation changes meanwhile, the answer is dropped. */
  track: Track;
  /** Switch: the target frames [M][C] used; control: the reference [N][C] used. */
  target?: Float64Array;
  reference?: Float64Array;
  /** Prefix of the note shown when it is done. */
  note?: string;
  /** The status before it started (a traced run goes back to it). */
  prevStatus: Status;
}

/** The last source of each kind the menu can switch back to. */
export interface RecentSources {
  file: Source | null;
  pose: Source | null;
  link: Source | null;
}

export interface AppState {
  status: Status;
  /** The sampling job in flight, if any. */
  job: Job | null;
  models: ModelEntry[];
  modelId: string | null;
  manifest: Manifest | null;
  loading: { phase: string; loaded: number; total: number; label: string } | null;
  backend: { name: string; reason: string; threads: number; fromCache: boolean; loadMs: number } | null;
  wantWebGPU: boolean;
  hasWebGPU: boolean;
  modelError: string | null;
  source: Source | null;
  recent: RecentSources;
  sourceError: string | null;
  sourceBusy: string | null;
  track: Track | null;
  settings: Settings;
  progress: { step: number; steps: number } | null;
  predictError: string | null;
  predictNote: string | null;
  layout: Layout;
  selected: number | null;
  showGt: boolean;
  /** Switch target [J][3] world; shown as a ghost. */
  target: Float32Array | null;
  editor: Editor;
  editorError: string | null;
  webglError: string | null;
  share: ShareState;
  /** Opening a share link failed: shown as a banner. */
  linkError: string | null;
  shared: SharedInfo | null;
  teach: TeachState;
}

/** Playback lives outside the store: it changes every frame and only the view and timeline read it. */
export const playhead = { frame: 0, playing: true, speed: 1 };

export function initialState(): AppState {
  return {
    status: 'loading',
    job: null,
    models: [],
    modelId: null,
    manifest: null,
    loading: null,
    backend: null,
    wantWebGPU: false,
    hasWebGPU: false,
    modelError: null,
    source: null,
    recent: { file: null, pose: null, link: null },
    sourceError: null,
    sourceBusy: null,
    track: null,
    settings: { samples: 10, steps: 100, sampler: 'ddim', grid: 'uniform', seed: 0, mode: 'predict', parts: [], switchFrames: 50, reference: 'gt', rigid: true },
    progress: null,
    predictError: null,
    predictNote: null,
    layout: 'overlay',
    selected: null,
    showGt: true,
    target: null,
    editor: { open: false, pose: null, undo: [], active: null },
    editorError: null,
    webglError: null,
    share: { url: null, bytes: 0, of: null, note: null, error: null },
    linkError: null,
    shared: null,
    teach: CLOSED_TEACH,
  };
}

export const CLOSED_TEACH: TeachState = Object.freeze({ open: false, busy: false, error: null, data: null, step: 0, playing: false });
export const CLOSED_EDITOR: Editor = Object.freeze({ open: false, pose: null, undo: [], active: null });

/** `recent` with `src` remembered under its kind (files, edited poses and links; examples and the rest pose are always in the menu). */
export function rememberSource(recent: RecentSources, src: Source | null): RecentSources {
  if (src?.kind === 'bvh') return { ...recent, file: src };
  if (src?.kind === 'pose') return { ...recent, pose: src };
  if (src?.kind === 'link') return { ...recent, link: src };
  return recent;
}

export type Listener = (s: AppState, prev: AppState) => void;

export interface Store {
  get(): AppState;
  set(patch: Partial<AppState> | ((s: AppState) => Partial<AppState>)): void;
  subscribe(l: Listener): () => void;
}

export function createStore(init: AppState): Store {
  let state = init;
  const listeners = new Set<Listener>();
  return {
    get: () => state,
    set(patch) {
      const prev = state;
      const p = typeof patch === 'function' ? patch(state) : patch;
      state = { ...state, ...p };
      for (const l of listeners) l(state, prev);
    },
    subscribe(l) {
      listeners.add(l);
      return () => listeners.delete(l);
    },
  };
}

/** Frames on the timeline (the teaching view shows a whole window, samples or not). */
export function timelineLength(t: Track | null, teach = false): number {
  if (!t) return 0;
  return t.samples || teach ? t.T - t.H + t.N : t.T;
}

/** The line under the view: how many samples, which one is highlighted, and which were conditioned (cond_per 'sample'). */
export function selectionText(sm: { K: number; conditionedSamples?: number[] | null } | null | undefined, selected: number | null): string {
  if (!sm) return 'Predict to see samples.';
  const cs = sm.conditionedSamples;
  if (selected !== null) {
    const how = !cs ? '' : cs[selected] === 1 ? ' (conditioned on the observation)' : ' (free: held to the observation by the completion alone, for diversity)';
    return `Sample #${selected + 1} of ${sm.K} highlighted${how}; click it again to clear.`;
  }
  const share = cs ? ` ${cs.filter((u) => u === 1).length} of them conditioned on the observation, the rest free for diversity.` : '';
  return `${sm.K} samples.${share} Click a skeleton to highlight one.`;
}
