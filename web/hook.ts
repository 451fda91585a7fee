/**
 * The read-only hook the end-to-end tests read (`window.__humanmac`): the state
 * the page shows, as plain copies, and a few helpers (screen positions, BVH read-back,
 * the teaching view's branches). Nothing here changes the app.
 */
import { readModelBvh } from '../src/bvh';
import { modelDims } from '../src/dims';
import { samplingConfig, withDefaults } from '../src/sampling';
import { knownDistance, maskAt, teachBranches } from '../src/teach';
import type { App } from './app';
import { playhead, timelineLength } from './state';
import type { View } from './view';

export function installTestHook(app: App, view: () => View | null): void {
  function copySamples(kind: 'world' | 'motion'): (Float32Array | Float64Array)[] | null {
    const sm = app.get().track?.samples;
    const t = app.get().track;
    if (!sm || !t) return null;
    const arr = kind === 'world' ? sm.world : sm.motion;
    const per = arr.length / sm.K;
    return Array.from({ length: sm.K }, (_, k) => arr.slice(k * per, (k + 1) * per));
  }
  const hook = {
    get status() { return app.get().status; },
    get model() {
      const m = app.get().manifest;
      if (!m) return null;
      const { J, H, N, C } = modelDims(m);
      return { id: m.id, J, joints: m.joints.slice(), parents: m.parents.slice(), groups: structuredClone(m.groups), fps: m.fps, H, N, C, switchFrames: m.switch_frames };
    },
    get backend() { return app.get().backend; },
    /** Current samples, world positions [N][J][3] each (root held at the last observed root). */
    get samples() { return copySamples('world'); },
    /** Current samples in model space [N][C] each. */
    get samplesModel() { return copySamples('motion'); },
    get lastPrediction() {
      const sm = app.get().track?.samples;
      return sm ? { ...samplingConfig(sm), K: sm.K, ms: sm.ms } : null;
    },
    /** The switch target: the drawn pose (world [J][3]) and the frames [M][C] the last switch prediction used. */
    get switchTarget() {
      const s = app.get();
      return { pose: s.target?.slice() ?? null, frames: s.track?.samples?.target?.slice() ?? null };
    },
    /** The parts the last control prediction held, and its reference [N][C]. */
    get controlledParts() { return app.get().track?.samples?.mode === 'control' ? app.get().track!.samples!.parts.slice() : []; },
    get reference() { return app.get().track?.samples?.reference?.slice() ?? null; },
    get observation() {
      const t = app.get().track;
      return t ? t.history.slice((t.T - t.H) * t.J * 3) : null;
    },
    get track() {
      const t = app.get().track;
      return t ? { T: t.T, H: t.H, N: t.N, root: t.root.slice(), hasGt: !!t.gt, continued: t.continued, timeline: timelineLength(t), errors: t.errors ? { ...t.errors, perSample: t.errors.perSample.slice() } : null } : null;
    },
    get editorPose() { return app.get().editor.pose?.slice() ?? null; },
    editorJointScreen: (j: number) => view()?.jointScreen(j) ?? null,
    sampleScreen: (k: number) => view()?.sampleScreen(k) ?? null,
    /** What the 3D view drew last: layout, frame, grid cells, each skeleton's joints in client pixels (web/view.ts drawnInfo). */
    drawn: () => view()?.drawnInfo() ?? null,
    /** Client pixels of a point in track coordinates (metres, z up), as the 3D view projects it now. */
    project: (p: number[]) => view()?.project(p) ?? null,
    /** The 3D view's camera: preset, viewing direction, target. */
    camera: () => view()?.cameraInfo() ?? null,
    /** The fixed frames of the timeline [T][J][3]: the observation, then continued samples. */
    get history() { return app.get().track?.history.slice() ?? null; },
    get selected() { return app.get().selected; },
    get playhead() { return { ...playhead }; },
    get marks() { return { ...app.marks }; },
    /** Longest main-thread time (ms) of the app's animation frame and progress handlers since the last reset. */
    get work() { return { ...app.work }; },
    resetWork() { Object.assign(app.work, { frame: 0, message: 0, frames: 0, messages: 0 }); },
    get renderer() { const v = view(); return v ? { software: v.software, name: v.rendererName, draws: v.stats.draws, drawMs: v.stats.drawMs } : null; },
    get errors() {
      const s = app.get();
      return { model: s.modelError, source: s.sourceError, predict: s.predictError, editor: s.editorError, webgl: s.webglError, link: s.linkError, share: s.share.error };
    },
    /** Final spectra [L][C] of each current sample. */
    get spectra() {
      const sm = app.get().track?.samples;
      if (!sm) return null;
      const per = sm.spectra.length / sm.K;
      return Array.from({ length: sm.K }, (_, k) => sm.spectra.slice(k * per, (k + 1) * per));
    },
    /** Where the current samples came from ('model' | 'link'). */
    get origin() { return app.get().track?.samples?.origin ?? null; },
    /** The share field (url, bytes) and the link this view was opened from. */
    get share() {
      const s = app.get();
      const fresh = s.share.of === (s.track?.samples ?? null);
      return { url: fresh ? s.share.url : null, bytes: fresh ? s.share.bytes : 0, error: s.share.error, linkError: s.linkError, shared: s.shared ? withDefaults(s.shared.view) : null };
    },
    /** A BVH text read back with the model's skeleton (src/bvh readModelBvh): positions [frames][J][3]. */
    readBvh(text: string) {
      const m = app.get().manifest;
      if (!m) return null;
      const mo = readModelBvh(text, m);
      return { frames: mo.frames, joints: mo.joints, fps: mo.fps, data: Array.from(mo.data) };
    },
    /** The teaching view: state, and the four branches (model space [N][C]) at a recorded step. */
    get teach() {
      const tc = app.get().teach;
      const d = tc.data;
      return {
        open: tc.open, busy: tc.busy, error: tc.error, step: tc.step, playing: tc.playing,
        steps: d ? d.index.length : 0, mode: d?.mode ?? null,
        info: d ? { index: d.index[tc.step], t: d.t[tc.step], tPrev: d.tPrev[tc.step], late: maskAt(d, tc.step).late } : null,
      };
    },
    teachBranches(step?: number) {
      const tc = app.get().teach;
      if (!tc.data) return null;
      const b = teachBranches(tc.data, step ?? tc.step);
      return { known: Array.from(b.known), unknown: Array.from(b.unknown), merged: Array.from(b.merged), x0: Array.from(b.x0) };
    },
    /** Mean distance (m) of the noisy-observation branch to the observation over the observed frames, at a recorded step. */
    teachKnownDistance(step: number) {
      const d = app.get().teach.data;
      return d ? knownDistance(d, step) : null;
    },
    /** Known cells of the mask in force at a recorded step: per frame, how many root-less joints are known. */
    teachMask(step?: number) {
      const tc = app.get().teach;
      const d = tc.data;
      if (!d) return null;
      const { mask } = maskAt(d, step ?? tc.step);
      return Array.from({ length: d.N }, (_, f) => {
        let n = 0;
        for (let c = 0; c < d.C; c += 3) n += mask[f * d.C + c];
        return n;
      });
    },
  };
  Object.defineProperty(window, '__humanmac', { value: Object.freeze(hook), writable: false, configurable: false });
}
