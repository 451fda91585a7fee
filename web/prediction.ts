/** Effects that run the model: predict, continue a sample, re-sample a link, the traced run of the teaching view. */
import { toModelSpace } from '../src/pose';
import type { RigidMode } from '../src/rigid';
import { samplingConfig, withDefaults } from '../src/sampling';
import type { App } from './app';
import { cancelJob, startJob } from './jobs';
import type { PredictWindow } from './protocol';
import { type AppState, CLOSED_TEACH, type JobRequest } from './state';
import { continueWith, observedWindow } from './track';

const TEACH_SAMPLES = 1;
const TEACH_MAX_STEPS = 100;

interface Window {
  window: PredictWindow;
  parts?: string[];
  /** Copies of what the window holds (its buffers go to the worker). */
  target?: Float64Array;
  reference?: Float64Array;
}

/** The window to complete in the current mode, or why there is none. */
export function buildWindow(s: AppState): Window | string {
  const m = s.manifest!, t = s.track!;
  const { H, N, J } = t;
  const C = m.channels;
  const observed = observedWindow(t);
  const mode = s.settings.mode;
  if (mode === 'predict') return { window: { observed } };
  if (mode === 'switch') {
    if (!s.target) return 'Draw a target pose first: press “Draw target pose”, drag joints, then “Use as target”.';
    const M = Math.max(1, Math.min(N - H, Math.round(s.settings.switchFrames)));
    const one = toModelSpace(s.target, 1, J);
    const target = new Float64Array(M * C);
    for (let i = 0; i < M; i++) target.set(one, i * C);
    return { window: { observed, target }, target: target.slice() };
  }
  const parts = s.settings.parts.filter((p) => p in m.groups);
  if (!parts.length) return 'Pick at least one body part to control.';
  let reference: Float64Array;
  const ref = s.settings.reference;
  if (ref === 'link') {
    const r = s.shared?.view.reference;
    if (!r || r.length !== N * C) return 'The shared link carried no reference motion: choose another reference.';
    reference = r.slice();
  } else if (ref === 'gt') {
    if (!t.gtModel || t.gtFrames < N - H) return 'This observation has no full real continuation: choose a sample as the reference (predict first), or load a clip of at least ' + ((t.N / m.fps).toFixed(1)) + ' s.';
    reference = new Float64Array(N * C);
    reference.set(observed, 0);
    reference.set(t.gtModel, H * C);
  } else {
    if (!t.samples || ref >= t.samples.K) return 'Predict first, then pick a sample as the reference (or load a clip long enough to have a real continuation).';
    reference = t.samples.motion.slice(ref * N * C, (ref + 1) * N * C);
  }
  return { window: { observed, reference }, parts, reference: reference.slice() };
}

/** The request for `w` with the current settings (K samples; the parts only in control mode). */
function requestFor(s: AppState, w: Window, samples: number): JobRequest {
  return { ...samplingConfig(s.settings), window: w.window, parts: w.parts ?? [], samples, seed: Math.trunc(s.settings.seed) >>> 0, rigid: rigidRequest(s) };
}

/** The rigid mode the settings ask for: the manifest's when the box is ticked ('end' if the manifest has none), else off. */
export function rigidRequest(s: AppState): RigidMode {
  const m = s.manifest?.rigid;
  return s.settings.rigid ? (m && m !== 'off' ? m : 'end') : 'off';
}

export function predict(app: App): void {
  const s = app.get();
  if (!s.manifest || !s.track || s.status === 'loading' || s.editor.open) return;
  const w = buildWindow(s);
  if (typeof w === 'string') return void app.store.set({ predictError: w });
  const K = Math.max(1, Math.min(50, Math.round(s.settings.samples) || 1));
  if (s.teach.open) cancelJob(app, 'teach');
  app.store.set({ settings: { ...s.settings, samples: K }, teach: s.teach.open ? CLOSED_TEACH : s.teach });
  startJob(app, { kind: 'predict', request: requestFor(app.get(), w, K), target: w.target, reference: w.reference });
}

/** Keep the highlighted (or first) sample as history and predict on from its end. */
export function continueSample(app: App): void {
  const s = app.get();
  const t = s.track;
  if (!t?.samples || s.status === 'sampling') return;
  const track = continueWith(t, s.selected ?? 0);
  app.store.set((st) => ({ track, selected: null, settings: { ...st.settings, mode: st.settings.mode === 'control' && st.settings.reference === 'gt' ? 'predict' : st.settings.mode } }));
  predict(app);
}

/** Run the model again on the link's own inputs (observation, target, reference, parts) with its seed, steps, sampler and grid. */
export function resample(app: App): void {
  const s = app.get();
  const sh = s.shared, m = s.manifest;
  if (!sh || !m || !s.track || s.source?.kind !== 'link' || s.status === 'sampling' || s.status === 'loading') return;
  const v = sh.view;
  const window: PredictWindow = { observed: toModelSpace(v.observation, m.t_his, m.joints.length) };
  if (v.target) window.target = v.target.slice();
  if (v.reference) window.reference = v.reference.slice();
  const config = withDefaults(v);
  app.store.set((st) => ({ settings: { ...st.settings, ...config } }));
  startJob(app, {
    kind: 'predict',
    request: { ...samplingConfig(config), window },
    target: v.target?.slice(), reference: v.reference?.slice(), note: 'Re-sampled from the link: ',
  });
}

/** Open the teaching view: one traced sampling of the current mode (K = 1), every step recorded in the worker. */
export function openTeach(app: App): void {
  const s = app.get();
  if (!s.manifest || !s.track || s.status === 'loading' || s.status === 'sampling' || s.editor.open) return;
  const w = buildWindow(s);
  if (typeof w === 'string') return void app.store.set({ teach: { ...CLOSED_TEACH, open: true, error: w } });
  app.store.set({ teach: { ...CLOSED_TEACH, open: true, busy: true } });
  startJob(app, { kind: 'teach', request: { ...requestFor(s, w, TEACH_SAMPLES), trace: { maxSteps: TEACH_MAX_STEPS } }, target: w.target, reference: w.reference });
}
