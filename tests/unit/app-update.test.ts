/** The app's pure transitions (web/update.ts): one job in flight, held as state; stale answers dropped. */
import { readdirSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import type { DoneOut } from '../../web/protocol';
import { type AppState, type Job, type Source, initialState, selectionText } from '../../web/state';
import { restPose } from '../../web/skeleton';
import { trackFromSource } from '../../web/track';
import { update } from '../../web/update';
import { modelDims } from '../../src/dims';
import { tinyManifest } from './fixtures';

const m = tinyManifest();
const { J, N, C } = modelDims(m);
const rest: Source = { kind: 'rest', label: 'Rest pose', frames: 1, data: restPose(m, m.bone_lengths), start: 0 };
const pose: Source = { ...rest, kind: 'pose', label: 'Edited pose' };

function ready(): AppState {
  return { ...initialState(), status: 'ready', manifest: m, source: rest, track: trackFromSource(rest, m) };
}

function job(s: AppState, id: number, kind: Job['kind'] = 'predict'): Job {
  return { id, kind, config: { mode: 'predict', parts: [], samples: 2, steps: 10, sampler: 'ddim', grid: 'uniform', seed: 3 }, observed: new Float64Array(m.t_his * C), track: s.track!, prevStatus: s.status };
}

function done(id: number, K = 2): DoneOut {
  return { status: 'done', id, motion: new Float64Array(K * N * C), spectra: new Float64Array(K * m.n_pre * C), samples: K, ms: 1234, condUsed: [1], condSamples: null, rigid: 'off', heldExact: false };
}

describe('update: the job in flight', () => {
  it('starts, reports progress and finishes one prediction; the samples replace the track\'s', () => {
    const base = ready();
    let s = update(base, { type: 'job-started', job: job(base, 7) });
    expect(s.status).toBe('sampling');
    expect(s.progress).toEqual({ step: 0, steps: 10 });
    s = update(s, { type: 'job-progress', id: 7, step: 4, steps: 10 });
    expect(s.progress).toEqual({ step: 4, steps: 10 });
    const d = done(7);
    s = update(s, { type: 'job-done', id: 7, done: d });
    expect(s.job).toBeNull();
    expect(s.status).toBe('done');
    expect(s.progress).toBeNull();
    expect(s.track!.samples!.motion).toBe(d.motion);
    expect(s.track!.samples!.world.length).toBe(2 * N * J * 3);
    expect(s.predictNote).toBe('2 samples × 10 DDIM steps in 1.23 s · seed 3');
  });
  it('drops the progress and answers of any other job', () => {
    const base = ready();
    const a = update(base, { type: 'job-started', job: job(base, 1) });
    const b = update(a, { type: 'job-started', job: job(a, 2) }); // replaces job 1
    expect(update(b, { type: 'job-progress', id: 1, step: 5, steps: 10 })).toBe(b);
    expect(update(b, { type: 'job-done', id: 1, done: done(1) })).toBe(b);
    expect(update(b, { type: 'job-failed', id: 1, error: 'x', cancelled: true })).toBe(b);
    expect(update(b, { type: 'job-done', id: 2, done: done(2) }).status).toBe('done');
  });
  it('a cancelled prediction goes back to ready (or done with samples) and says so; a failed one shows the error', () => {
    const base = ready();
    const s = update(base, { type: 'job-started', job: job(base, 3) });
    const c = update(s, { type: 'job-failed', id: 3, error: 'cancelled', cancelled: true });
    expect([c.status, c.predictNote, c.job]).toEqual(['ready', 'Cancelled.', null]);
    const f = update(s, { type: 'job-failed', id: 3, error: 'out of memory', cancelled: false });
    expect([f.status, f.predictError]).toEqual(['error', 'Prediction failed: out of memory']);
  });
  it('drops samples made for an observation that changed meanwhile', () => {
    const base = ready();
    let s = update(base, { type: 'job-started', job: job(base, 4) });
    s = update(s, { type: 'source', source: pose, track: trackFromSource(pose, m) });
    const after = update(s, { type: 'job-done', id: 4, done: done(4) });
    expect(after.track!.samples).toBeNull();
    expect(after.track).toBe(s.track);
    expect([after.status, after.job]).toEqual(['ready', null]);
  });
  it('a traced run fills the teaching view when it is still open, and returns to the status it started from', () => {
    const base = { ...ready(), teach: { ...initialState().teach, open: true, busy: true } };
    let s = update(base, { type: 'job-started', job: job(base, 5, 'teach') });
    const d = { ...done(5, 1), trace: { steps: 10, index: new Int32Array(2), t: new Int32Array(2), tPrev: new Int32Array(2), x: new Float32Array(1), x0: new Float32Array(1), known: new Float32Array(1), unknown: new Float32Array(1), mask: new Uint8Array(1), lateT: 200 } };
    s = update(s, { type: 'job-done', id: 5, done: d });
    expect(s.status).toBe('ready');
    expect(s.teach.busy).toBe(false);
    expect(s.teach.data!.x).toBe(d.trace.x);
    expect(s.teach.data!.K).toBe(1);
    expect(s.track!.samples).toBeNull(); // a traced run never replaces the samples
    // closed meanwhile: nothing shown
    const closed = update(update(base, { type: 'job-started', job: job(base, 6, 'teach') }), { type: 'source', source: pose, track: trackFromSource(pose, m) });
    expect(update(closed, { type: 'job-done', id: 6, done: { ...d, id: 6 } }).teach.data).toBeNull();
  });
  it('a new source closes the teaching view, remembers files, poses and links, and picks the reference', () => {
    const s = update(ready(), { type: 'source', source: pose, track: trackFromSource(pose, m) });
    expect(s.recent).toEqual({ file: null, pose, link: null });
    expect(s.teach.open).toBe(false);
    expect(s.settings.reference).toBe(0); // a still pose has no real continuation
    expect(update(s, { type: 'source', source: rest, track: trackFromSource(rest, m) }).recent.pose).toBe(pose);
  });
});

describe('the selection line', () => {
  it('says which samples were conditioned when a model conditions a share of them (cond_per sample)', () => {
    const base = ready();
    let s = update(base, { type: 'job-started', job: job(base, 4) });
    s = update(s, { type: 'job-done', id: 4, done: { ...done(4), condSamples: [1, 0] } });
    const sm = s.track!.samples!;
    expect(sm.conditionedSamples).toEqual([1, 0]);
    expect(selectionText(sm, null)).toBe('2 samples. 1 of them conditioned on the observation, the rest free for diversity. Click a skeleton to highlight one.');
    expect(selectionText(sm, 0)).toMatch(/^Sample #1 of 2 highlighted \(conditioned on the observation\)/);
    expect(selectionText(sm, 1)).toMatch(/^Sample #2 of 2 highlighted \(free: held to the observation by the completion alone/);
    // per window (every shipped H36M model): no note
    expect(selectionText({ K: 10, conditionedSamples: null }, 3)).toBe('Sample #4 of 10 highlighted; click it again to clear.');
    expect(selectionText(null, null)).toBe('Predict to see samples.');
  });
});

describe('web/ imports', () => {
  it('have no cycle', () => {
    const dir = join(__dirname, '..', '..', 'web');
    const files = readdirSync(dir).filter((f) => f.endsWith('.ts'));
    const deps = Object.fromEntries(files.map((f) => [f, [...readFileSync(join(dir, f), 'utf8').matchAll(/from '\.\/([\w-]+)'/g)].map((x) => `${x[1]}.ts`).filter((x) => files.includes(x))]));
    const cycles: string[] = [];
    const done = new Set<string>();
    const visit = (f: string, path: string[]) => {
      if (path.includes(f)) return void cycles.push([...path.slice(path.indexOf(f)), f].join(' -> '));
      if (done.has(f)) return;
      for (const d of deps[f]) visit(d, [...path, f]);
      done.add(f);
    };
    files.forEach((f) => visit(f, []));
    expect(deps['ui.ts']).toContain('actions.ts');
    expect(cycles).toEqual([]);
  });
});
