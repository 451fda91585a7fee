/**
 * The app's transitions as a pure function: `update(state, event) -> state`. No DOM,
 * no worker, no timers: the effects (web/jobs.ts, web/models.ts, ...) talk to the
 * outside world and dispatch what happened. The job in flight is state (`state.job`),
 * so an answer for any other job is dropped here, in one place.
 */
import { gridSuffix } from '../src/grid';
import type { DoneOut } from './protocol';
import { type AppState, CLOSED_TEACH, type Job, type Source, type Status, type TeachData, type Track, rememberSource } from './state';
import { withSamples } from './track';

export type AppEvent =
  /** A job was sent to the worker; it replaces any job in flight. */
  | { type: 'job-started'; job: Job }
  | { type: 'job-progress'; id: number; step: number; steps: number }
  | { type: 'job-done'; id: number; done: DoneOut }
  | { type: 'job-failed'; id: number; error: string; cancelled: boolean }
  /** A new observation (its track built from the current manifest). */
  | { type: 'source'; source: Source; track: Track };

export function update(s: AppState, e: AppEvent): AppState {
  switch (e.type) {
    case 'job-started':
      return { ...s, job: e.job, status: 'sampling', progress: { step: 0, steps: e.job.config.steps }, predictError: null, ...(e.job.kind === 'predict' ? { predictNote: null } : {}) };
    case 'job-progress':
      return s.job?.id === e.id ? { ...s, progress: { step: e.step, steps: e.steps } } : s;
    case 'job-done':
      if (s.job?.id !== e.id) return s;
      return s.job.kind === 'predict' ? predictionDone(s, s.job, e.done) : tracedRunDone(s, s.job, e.done);
    case 'job-failed': {
      const job = s.job;
      if (job?.id !== e.id) return s;
      if (job.kind === 'predict') {
        return e.cancelled
          ? { ...s, job: null, status: s.track?.samples ? 'done' : 'ready', progress: null, predictNote: 'Cancelled.' }
          : { ...s, job: null, status: 'error', progress: null, predictError: `Prediction failed: ${e.error}` };
      }
      const error = e.cancelled ? 'Cancelled.' : `The traced run failed: ${e.error}`;
      return { ...s, job: null, status: statusAfterTrace(s, job), progress: null, teach: { ...s.teach, busy: false, error } };
    }
    case 'source':
      return {
        ...s,
        source: e.source,
        recent: rememberSource(s.recent, e.source),
        sourceError: null,
        track: e.track,
        selected: null,
        progress: null,
        predictError: null,
        status: s.status === 'done' ? 'ready' : s.status,
        settings: { ...s.settings, reference: e.track.gt && e.track.gtFrames === e.track.N - e.track.H ? 'gt' : 0 },
        shared: null,
        teach: CLOSED_TEACH,
      };
  }
}

/** A traced run goes back to 'done' when there are samples (or were), else 'ready'. */
function statusAfterTrace(s: AppState, job: Job): Status {
  return s.track?.samples ? 'done' : job.prevStatus === 'done' ? 'done' : 'ready';
}

function predictionDone(s: AppState, job: Job, d: DoneOut): AppState {
  if (s.track !== job.track) return { ...s, job: null, status: s.track?.samples ? 'done' : 'ready', progress: null }; // the observation changed meanwhile
  const r = job.config;
  const track = withSamples(job.track, {
    ...r, K: d.samples, motion: d.motion, spectra: d.spectra, conditioned: d.condUsed[0] === 1, conditionedSamples: d.condSamples, origin: 'model', ms: d.ms, rigid: d.rigid,
    ...(d.heldExact ? { heldExact: true } : {}), target: job.target, reference: job.reference,
  });
  const selected = s.selected !== null && s.selected < d.samples ? s.selected : null;
  const g = gridSuffix(r.grid);
  const predictNote = `${job.note ?? ''}${d.samples} sample${d.samples > 1 ? 's' : ''} × ${r.steps} ${r.sampler.toUpperCase()} steps${g && `${g},`} in ${(d.ms / 1000).toFixed(2)} s · seed ${r.seed}`;
  return { ...s, job: null, track, status: 'done', progress: null, selected, predictNote };
}

function tracedRunDone(s: AppState, job: Job, d: DoneOut): AppState {
  const status = statusAfterTrace(s, job);
  const m = s.manifest;
  if (!d.trace || !m || s.track !== job.track || !s.teach.open) {
    return { ...s, job: null, status, progress: null, teach: s.teach.open ? { ...s.teach, busy: false } : CLOSED_TEACH };
  }
  const t = job.track;
  const data: TeachData = {
    ...d.trace, ...job.config, K: d.samples, N: t.N, H: t.H, L: m.n_pre, C: m.channels, J: t.J,
    observed: job.observed, root: [t.root[0], t.root[1], t.root[2]], targetFrames: job.target ? job.target.length / m.channels : 0,
  };
  return { ...s, job: null, status, progress: null, teach: { open: true, busy: false, error: null, data, step: 0, playing: false } };
}
