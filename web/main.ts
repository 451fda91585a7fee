/**
 * Entry: wiring only. The app context (store, worker engine), the actions, the
 * panel, the 3D view, the animation loop and the start-up (model index, share
 * link or default model). Data flows: user action -> effect (web/models.ts,
 * observation.ts, prediction.ts, links.ts, editor.ts, export.ts) -> worker ->
 * `update(state, event)` (web/update.ts) -> store -> ui.ts and view.ts.
 */
import './style.css';
import { completeOffline } from './sw-gate'; // first: on a first visit that reloads under the service worker, nothing below runs
import { payloadFromUrl } from '../src/share/codec';
import { createActions } from './actions';
import { createApp, errorText } from './app';
import { editorActive, editorDrag } from './editor';
import { installTestHook } from './hook';
import { openLink } from './links';
import { describeModels, readModelIndex, threadsParam, useDefaultModel } from './models';
import { playhead, timelineLength } from './state';
import { bindUi } from './ui';
import { View } from './view';

const app = createApp();
const { store } = app;
const wantsWebGPU = () => 'gpu' in navigator && !!(navigator as Navigator & { gpu?: unknown }).gpu && app.params.get('webgpu') === '1';
// the worker starts onnxruntime while the page sets itself up and reads the model index (not for a share
// link: its samples are drawn first, and the runtime would take the cores they are drawn with)
if (payloadFromUrl(location.href) === null) app.engine.prepare({ ortBase: new URL('ort/', app.baseUrl).href, wantWebGPU: wantsWebGPU(), cores: navigator.hardwareConcurrency || 1, threads: threadsParam(app.params) });
const actions = createActions(app);
let view: View | null = null;

function startView(): void {
  try {
    view = new View(document.getElementById('viewport')!, {
      select: (k) => actions.select(k),
      editPose: (pose, begin) => editorDrag(app, pose, begin),
      editActive: (j) => editorActive(app, j),
    });
  } catch (e) {
    store.set({ webglError: `3D view unavailable: WebGL could not start (${errorText(e)}). Predictions still run; the numbers are in the panel.` });
  }
}

let last = performance.now();
function frame(now: number): void {
  const t0 = performance.now();
  const dt = Math.min(0.1, (now - last) / 1000);
  last = now;
  const s = store.get();
  const n = timelineLength(s.track, !!(s.teach.open && s.teach.data));
  const fps = s.manifest?.fps ?? 50;
  if (n > 0 && playhead.playing && !s.editor.open) {
    playhead.frame += dt * fps * playhead.speed;
    if (playhead.frame >= n) playhead.frame = 0;
  }
  if (playhead.frame >= n) playhead.frame = Math.max(0, n - 1);
  ui.tick();
  view?.update(s);
  app.work.frame = Math.max(app.work.frame, performance.now() - t0);
  app.work.frames++;
  requestAnimationFrame(frame);
}

const ui = bindUi(store, actions);
startView();
requestAnimationFrame(frame);
installTestHook(app, () => view);

async function init(): Promise<void> {
  const gpu = 'gpu' in navigator && !!(navigator as Navigator & { gpu?: unknown }).gpu;
  const models = await readModelIndex(app.baseUrl);
  store.set({ models, hasWebGPU: gpu, wantWebGPU: wantsWebGPU() });
  const payload = payloadFromUrl(location.href);
  if (payload !== null) await openLink(app, payload, true);
  else await useDefaultModel(app);
  void describeModels(app);
  // a link pasted into this tab's address bar
  window.addEventListener('hashchange', () => {
    const p = payloadFromUrl(location.href);
    if (p !== null && store.get().status !== 'loading') actions.openLink(p, false);
  });
}

window.addEventListener('unhandledrejection', (e) => {
  // every async path reports its own errors; anything else is shown, not thrown at the console
  e.preventDefault();
  store.set({ predictError: `Unexpected error: ${errorText(e.reason)}` });
});

void init().then(completeOffline);
