/**
 * The side panel and the timeline: DOM events -> actions/store, state -> DOM.
 * User and file content only ever goes through textContent / option.text.
 */
import type { Mode } from '../src/completion';
import type { SamplerKind } from '../src/sampler';
import { modelDims } from '../src/dims';
import { gridSuffix, stepChoices } from '../src/grid';
import type { GridKind } from '../src/schedule';
import type { Actions } from './actions';
import { examplesFor } from './examples';
import { sizeText } from './share';
import { bindTeach } from './teach';
import { exportVideo, recording } from './video';
import { type AppState, type Layout, type Store, playhead, selectionText, timelineLength } from './state';

const $ = <T extends HTMLElement = HTMLElement>(id: string): T => {
  const el = document.getElementById(id);
  if (!el) throw new Error(`#${id} is missing from index.html`);
  return el as T;
};

function show(el: HTMLElement, on: boolean): void {
  el.hidden = !on;
}

function setText(el: HTMLElement, text: string): void {
  if (el.textContent !== text) el.textContent = text;
}

function setError(el: HTMLElement, msg: string | null): void {
  show(el, !!msg);
  setText(el, msg ?? '');
}

function fillSelect(sel: HTMLSelectElement, options: [string, string][], value: string): void {
  const key = JSON.stringify(options);
  if (sel.dataset.key !== key) {
    sel.replaceChildren(...options.map(([v, label]) => new Option(label, v)));
    sel.dataset.key = key;
  }
  if (sel.value !== value) sel.value = value;
}

const MB = (n: number) => (n / 1e6).toFixed(1);
const GRID_LABELS: [GridKind, string][] = [['uniform', 'uniform (reference)'], ['linear', 'linear (trailing)'], ['quadratic', 'quadratic'], ['signal', 'signal (even in sqrt ᾱ)']];
const PART_LABELS: Record<string, string> = { right_leg: 'Right leg', left_leg: 'Left leg', torso: 'Torso & head', left_arm: 'Left arm', right_arm: 'Right arm' };
const partLabel = (p: string) => PART_LABELS[p] ?? p.replace(/_/g, ' ').replace(/^./, (c) => c.toUpperCase());

/** A part of the panel and the state fields it reads. */
interface Section {
  deps: (keyof AppState)[];
  draw(s: AppState): void;
}
const section = (deps: (keyof AppState)[], draw: (s: AppState) => void): Section => ({ deps, draw });

/** Share and the exports need samples on screen, no job running and the pose editor closed. */
const canUseResults = (s: AppState) => !!s.track?.samples && s.status !== 'loading' && s.status !== 'sampling' && !s.editor.open;

export function bindUi(store: Store, actions: Actions): { tick(): void } {
  const el = {
    model: $<HTMLSelectElement>('model'),
    load: $('load'), loadBar: $('load-bar'), loadText: $('load-text'),
    webgpu: $<HTMLInputElement>('webgpu'), backend: $('backend'), modelError: $('model-error'),
    source: $<HTMLSelectElement>('source'), file: $<HTMLInputElement>('file'),
    obsRange: $('obs-range'), obsStart: $<HTMLInputElement>('obs-start'), obsStartText: $('obs-start-text'), obsInfo: $('obs-info'), fileError: $('file-error'),
    mode: $<HTMLSelectElement>('mode'), samples: $<HTMLInputElement>('samples'), steps: $<HTMLSelectElement>('steps'), sampler: $<HTMLSelectElement>('sampler'), grid: $<HTMLSelectElement>('grid'),
    seed: $<HTMLInputElement>('seed'), dice: $('dice'), rigid: $<HTMLInputElement>('rigid'),
    switchBox: $('switch-box'), switchFrames: $<HTMLInputElement>('switch-frames'), editTarget: $<HTMLButtonElement>('edit-target'), targetInfo: $('target-info'),
    controlBox: $('control-box'), parts: $('parts'), reference: $<HTMLSelectElement>('control-reference'),
    predict: $<HTMLButtonElement>('predict'), cancel: $<HTMLButtonElement>('cancel'),
    progress: $('progress'), progressBar: $('progress-bar'), progressText: $('progress-text'), predictNote: $('predict-note'), predictError: $('predict-error'),
    layout: $('layout'), showGt: $<HTMLInputElement>('show-gt'), metrics: $('metrics'), selection: $('selection'),
    cont: $<HTMLButtonElement>('continue'), reset: $<HTMLButtonElement>('reset-track'), share: $<HTMLButtonElement>('share'),
    editorBar: $('editor-bar'), editorError: $('editor-error'), dropzone: $('dropzone'), webglError: $('webgl-error'), chip: $('status-chip'),
    tagline: $('tagline'),
    shareBox: $('share-box'), shareUrl: $<HTMLInputElement>('share-url'), shareSize: $('share-size'), shareEncodeError: $('share-encode-error'),
    sharedBox: $('shared-box'), sharedText: $('shared-text'), resample: $<HTMLButtonElement>('resample'),
    exportJson: $<HTMLButtonElement>('export-json'), exportBvh: $<HTMLButtonElement>('export-bvh'), exportVideo: $<HTMLButtonElement>('export-video'), teach: $<HTMLButtonElement>('teach'),
    advancedSummary: $('advanced-summary'),
    linkError: $('share-error'), linkErrorText: $('share-error-text'), linkErrorClose: $('share-error-close'),
    play: $<HTMLButtonElement>('play'), timeline: $<HTMLInputElement>('timeline'), trackBg: $('track-bg'), time: $('time'), speed: $<HTMLSelectElement>('speed'),
  };
  const settings = (patch: Partial<AppState['settings']>) => store.set((s) => ({ settings: { ...s.settings, ...patch } }));

  // ------------------------------------------------------------ events
  el.model.addEventListener('change', () => actions.loadModel(el.model.value));
  el.webgpu.addEventListener('change', () => actions.setWebGPU(el.webgpu.checked));
  el.source.addEventListener('change', () => {
    const v = el.source.value;
    const m = store.get().manifest;
    if (!m) return;
    if (v === 'rest') actions.useRest();
    else if (v.startsWith('ex:')) {
      const ref = examplesFor(m.id, m.variant_of)[Number(v.slice(3))];
      if (ref) actions.useExample(ref);
    } else if (v === 'file' || v === 'pose' || v === 'link') {
      const src = store.get().recent[v];
      if (src) actions.usePrevious(src);
    }
  });
  el.file.addEventListener('change', () => {
    const f = el.file.files?.[0];
    if (f) actions.openFile(f);
    el.file.value = '';
  });
  let dragDepth = 0;
  window.addEventListener('dragenter', (e) => {
    if (!e.dataTransfer?.types.includes('Files')) return;
    dragDepth++;
    show(el.dropzone, true);
  });
  window.addEventListener('dragleave', () => {
    dragDepth = Math.max(0, dragDepth - 1);
    if (!dragDepth) show(el.dropzone, false);
  });
  window.addEventListener('dragover', (e) => {
    if (e.dataTransfer?.types.includes('Files')) e.preventDefault();
  });
  window.addEventListener('drop', (e) => {
    e.preventDefault();
    dragDepth = 0;
    show(el.dropzone, false);
    const f = e.dataTransfer?.files?.[0];
    if (f) actions.openFile(f);
  });
  el.obsStart.addEventListener('input', () => actions.setStart(Number(el.obsStart.value)));

  el.mode.addEventListener('change', () => settings({ mode: el.mode.value as Mode }));
  el.samples.addEventListener('change', () => {
    const n = Math.max(1, Math.min(50, Math.round(Number(el.samples.value)) || 1));
    el.samples.value = String(n);
    settings({ samples: n });
  });
  el.steps.addEventListener('change', () => settings({ steps: Number(el.steps.value) }));
  el.sampler.addEventListener('change', () => settings({ sampler: el.sampler.value as SamplerKind }));
  el.grid.addEventListener('change', () => actions.setGrid(el.grid.value as GridKind));
  el.rigid.addEventListener('change', () => settings({ rigid: el.rigid.checked }));
  el.seed.addEventListener('change', () => {
    const n = Math.max(0, Math.min(2 ** 32 - 1, Math.trunc(Number(el.seed.value)) || 0));
    el.seed.value = String(n);
    settings({ seed: n });
  });
  el.dice.addEventListener('click', () => actions.newSeed());
  el.switchFrames.addEventListener('change', () => {
    const m = store.get().manifest;
    const max = m?.t_pred ?? 100;
    const n = Math.max(1, Math.min(max, Math.round(Number(el.switchFrames.value)) || 1));
    el.switchFrames.value = String(n);
    settings({ switchFrames: n });
  });
  el.editTarget.addEventListener('click', () => actions.openEditor());
  el.reference.addEventListener('change', () => settings({ reference: el.reference.value === 'gt' || el.reference.value === 'link' ? el.reference.value : Number(el.reference.value) }));
  el.predict.addEventListener('click', () => actions.predict());
  el.cancel.addEventListener('click', () => actions.cancel());
  el.layout.addEventListener('click', (e) => {
    const b = (e.target as HTMLElement).closest('button');
    if (b?.dataset.layout) store.set({ layout: b.dataset.layout as Layout });
  });
  el.showGt.addEventListener('change', () => store.set({ showGt: el.showGt.checked }));
  el.cont.addEventListener('click', () => actions.continueSample());
  el.reset.addEventListener('click', () => actions.resetTrack());
  el.share.addEventListener('click', () => actions.share());
  el.shareUrl.addEventListener('focus', () => el.shareUrl.select());
  el.resample.addEventListener('click', () => actions.resample());
  el.exportJson.addEventListener('click', () => actions.exportJson());
  el.exportBvh.addEventListener('click', () => actions.exportBvh());
  const videoProgress = (sec: number | null, total: number) => {
    el.exportVideo.disabled = sec !== null || !canUseResults(store.get());
    setText(el.exportVideo, sec === null ? 'Video' : `Recording ${sec.toFixed(1)} / ${total.toFixed(1)} s`);
    el.exportVideo.dataset.recording = String(sec !== null);
  };
  el.exportVideo.addEventListener('click', () => void exportVideo(store, videoProgress));
  el.teach.addEventListener('click', () => actions.openTeach());
  el.linkErrorClose.addEventListener('click', () => actions.dismissLinkError());
  const teach = bindTeach(store, actions);
  el.editorBar.addEventListener('click', (e) => {
    const b = (e.target as HTMLElement).closest('button');
    if (!b) return;
    if (b.dataset.start) actions.editorFrom(b.dataset.start as 'end' | 'rest' | 'frame');
    else if (b.id === 'editor-mirror') actions.editorMirror();
    else if (b.id === 'editor-undo') actions.editorUndo();
    else if (b.id === 'editor-done') actions.editorDone();
    else if (b.id === 'editor-observe') actions.editorObserve();
    else if (b.id === 'editor-close') actions.closeEditor();
  });

  const togglePlay = () => {
    playhead.playing = !playhead.playing;
    renderPlay();
  };
  const renderPlay = () => {
    el.play.classList.toggle('paused', !playhead.playing);
    el.play.setAttribute('aria-pressed', String(playhead.playing));
  };
  el.play.addEventListener('click', togglePlay);
  let resumeAfterScrub = false;
  el.timeline.addEventListener('pointerdown', () => {
    resumeAfterScrub = playhead.playing;
    playhead.playing = false;
    renderPlay();
  });
  el.timeline.addEventListener('input', () => {
    playhead.frame = Number(el.timeline.value);
  });
  el.timeline.addEventListener('change', () => {
    playhead.frame = Number(el.timeline.value);
    if (resumeAfterScrub) {
      playhead.playing = true;
      resumeAfterScrub = false;
      renderPlay();
    }
  });
  el.speed.addEventListener('change', () => {
    playhead.speed = Number(el.speed.value) || 1;
  });
  document.addEventListener('keydown', (e) => {
    const t = e.target as HTMLElement;
    if (t.closest('input[type=number], input[type=text], input[type=range], select, textarea, [contenteditable]')) return;
    if (e.code === 'Space' || e.key === ' ') {
      e.preventDefault();
      togglePlay();
    } else if (e.key === 'ArrowLeft' || e.key === 'ArrowRight') {
      // step one frame (shift: ten), paused
      const st = store.get();
      const n = timelineLength(st.track, !!(st.teach.open && st.teach.data));
      if (!n) return;
      e.preventDefault();
      playhead.playing = false;
      renderPlay();
      const d = (e.key === 'ArrowLeft' ? -1 : 1) * (e.shiftKey ? 10 : 1);
      playhead.frame = Math.max(0, Math.min(n - 1, Math.floor(playhead.frame) + d));
    }
  });
  window.addEventListener('keydown', (e) => {
    if (e.key === 'Escape' && store.get().editor.open) actions.closeEditor();
  });

  // ------------------------------------------------------------ render
  // each section draws only when a field of the state it reads has changed (a progress step redraws the progress bar, the chip and the teaching status)
  const sections: Section[] = [
    section(['status', 'manifest', 'models', 'modelId', 'loading', 'wantWebGPU', 'hasWebGPU', 'backend', 'modelError'], (s) => {
      const m = s.manifest;
      const busy = s.status === 'loading' || s.status === 'sampling';
      // model
      if (m) setText(el.tagline, `Many plausible ${+(m.t_pred / m.fps).toFixed(2)} s futures of a 3D skeleton from ${+(m.t_his / m.fps).toFixed(2)} s of motion: a diffusion model, running in this page.`);
      fillSelect(el.model, s.models.map((x) => [x.id, x.label]), s.modelId ?? s.models.find((x) => x.isDefault)?.id ?? '');
      el.model.disabled = busy || s.models.length < 2;
      show(el.load, !!s.loading);
      if (s.loading) {
        const { phase, loaded, total } = s.loading;
        const frac = total > 0 ? Math.min(1, loaded / total) : 0;
        el.loadBar.style.width = `${(phase === 'download' ? frac : 1) * 100}%`;
        const text: Record<string, string> = {
          manifest: 'Reading the model manifest…',
          download: total ? `Downloading the model: ${MB(loaded)} / ${MB(total)} MB` : `Downloading the model: ${MB(loaded)} MB`,
          cache: 'Reading the model from the browser cache…',
          verify: 'Checking the model file (sha256)…',
          session: 'Starting onnxruntime…',
        };
        setText(el.loadText, text[phase] ?? phase);
      }
      el.webgpu.checked = s.wantWebGPU;
      el.webgpu.disabled = !s.hasWebGPU || busy;
      el.webgpu.parentElement!.title = s.hasWebGPU ? 'Run the network on the GPU with WebGPU' : 'WebGPU is not available in this browser';
      const gpuNote = s.hasWebGPU ? '' : ' · WebGPU is not available in this browser';
      setText(el.backend, s.backend ? `Backend: ${s.backend.reason}${s.backend.fromCache ? ' · model from cache' : ''}${gpuNote}` : `Backend: starting…${gpuNote}`);
      el.backend.dataset.backend = s.backend?.name ?? '';
      setError(el.modelError, s.modelError);
    }),
    section(['manifest', 'source', 'recent', 'editor', 'sourceBusy', 'sourceError'], (s) => {
      const m = s.manifest;
      const src = s.source;
      // observation
      const recent = s.recent;
      const opts: [string, string][] = [];
      if (m) examplesFor(m.id, m.variant_of).forEach((ex, i) => opts.push([`ex:${i}`, `Example: ${ex.label}`]));
      opts.push(['rest', 'Rest pose (standing still)']);
      if (recent.file) opts.push(['file', `File: ${recent.file.label}`]);
      if (recent.pose) opts.push(['pose', 'Edited pose (still)']);
      if (recent.link) opts.push(['link', 'Shared link']);
      let value = 'rest';
      if (src?.kind === 'example' && m) value = `ex:${examplesFor(m.id, m.variant_of).findIndex((e) => e.label === src.label)}`;
      else if (src?.kind === 'bvh') value = 'file';
      else if (src?.kind === 'pose') value = 'pose';
      else if (src?.kind === 'link') value = 'link';
      fillSelect(el.source, opts, value);
      el.source.disabled = !m || s.editor.open;
      el.file.disabled = !m;
      if (src && m) {
        const { H, N } = modelDims(m);
        const long = src.frames > H;
        show(el.obsRange, long);
        el.obsStart.max = String(Math.max(0, src.frames - H));
        if (el.obsStart.value !== String(src.start)) el.obsStart.value = String(src.start);
        const sec = (f: number) => (f / m.fps).toFixed(2);
        setText(el.obsStartText, `frames ${src.start}–${src.start + H - 1} (${sec(src.start)}–${sec(src.start + H)} s)`);
        const G = Math.max(0, Math.min(N - H, src.frames - src.start - H));
        const lines = [
          `${src.label}: ${src.frames} frame${src.frames > 1 ? 's' : ''} (${sec(src.frames)} s) at ${m.fps} fps.`,
          long ? (G === N - H ? 'Its continuation is the ground truth (ADE/FDE).'
            : G > 0 ? `Its continuation (${sec(G)} s of the ${sec(N - H)} s predicted) is the ground truth: ADE/FDE over those ${sec(G)} s.`
              : 'No ground truth for this window (the clip ends with it).') : '',
          src.note ? `Import: ${src.note}.` : '',
          s.sourceBusy ?? '',
        ];
        setText(el.obsInfo, lines.filter(Boolean).join(' '));
      } else {
        show(el.obsRange, false);
        setText(el.obsInfo, s.sourceBusy ?? '');
      }
      setError(el.fileError, s.sourceError);
    }),
    section(['settings', 'manifest', 'status', 'track', 'target', 'editor', 'shared', 'source'], (s) => {
      const m = s.manifest;
      const st = s.settings;
      // prediction settings
      if (el.mode.value !== st.mode) el.mode.value = st.mode;
      if (document.activeElement !== el.samples && el.samples.value !== String(st.samples)) el.samples.value = String(st.samples);
      const defGrid = m ? m.default_grid ?? 'uniform' : null;
      // a step count from a link may be one the list does not offer: it is shown too
      const offered = stepChoices(st.grid, m?.noise_steps ?? 1000);
      const counts = offered.includes(st.steps) ? offered : [...offered, st.steps].sort((a, b) => a - b);
      const stepOpts = counts.map((n): [string, string] => [String(n), `${n}${m && n === m.default_steps && st.grid === defGrid ? ' (default)' : ''}`]);
      fillSelect(el.steps, stepOpts, String(st.steps));
      if (el.sampler.value !== st.sampler) el.sampler.value = st.sampler;
      fillSelect(el.grid, GRID_LABELS.map(([g, label]): [string, string] => [g, `${label}${g === defGrid ? ' (default)' : ''}`]), st.grid);
      if (document.activeElement !== el.seed && el.seed.value !== String(st.seed)) el.seed.value = String(st.seed);
      el.rigid.checked = st.rigid;
      setText(el.advancedSummary, `${st.steps} ${st.sampler === 'ddim' ? 'DDIM' : 'DPM-Solver++'} steps · ${st.grid} grid · seed ${st.seed}${st.rigid ? '' : ' · bones free'}`);
      for (const x of [el.mode, el.samples, el.steps, el.sampler, el.grid, el.seed, el.dice as HTMLButtonElement, el.rigid, el.switchFrames, el.reference]) (x as HTMLInputElement).disabled = s.status === 'sampling' || !m;

      show(el.switchBox, st.mode === 'switch');
      if (m) el.switchFrames.max = String(m.t_pred);
      if (document.activeElement !== el.switchFrames && el.switchFrames.value !== String(st.switchFrames)) el.switchFrames.value = String(st.switchFrames);
      el.editTarget.disabled = !s.track || s.status === 'sampling' || s.editor.open;
      setText(el.editTarget, s.target ? 'Edit target pose' : 'Draw target pose');
      setText(el.targetInfo, s.target
        ? `Target set: the last ${st.switchFrames} frame${st.switchFrames > 1 ? 's' : ''} (${m ? (st.switchFrames / m.fps).toFixed(2) : '?'} s) hold it. Shown as an orange ghost.`
        : 'No target pose yet: draw one, starting from the end pose, a rest pose or any frame.');

      show(el.controlBox, st.mode === 'control');
      if (m) {
        const key = Object.keys(m.groups).join();
        if (el.parts.dataset.key !== `${m.id}:${key}`) {
          el.parts.dataset.key = `${m.id}:${key}`;
          el.parts.replaceChildren(...Object.keys(m.groups).map((g) => {
            const label = document.createElement('label');
            label.className = 'check';
            const cb = document.createElement('input');
            cb.type = 'checkbox';
            cb.value = g;
            cb.dataset.testid = `parts-${g}`;
            cb.addEventListener('change', () => {
              const cur = new Set(store.get().settings.parts);
              if (cb.checked) cur.add(g);
              else cur.delete(g);
              settings({ parts: Object.keys(m.groups).filter((p) => cur.has(p)) });
            });
            label.append(cb, document.createTextNode(partLabel(g)));
            return label;
          }));
        }
        for (const cb of el.parts.querySelectorAll('input')) {
          cb.checked = st.parts.includes(cb.value);
          cb.disabled = s.status === 'sampling';
        }
      }
      const refOpts: [string, string][] = [];
      if (s.track?.gt && s.track.gtFrames === s.track.N - s.track.H) refOpts.push(['gt', 'Real continuation of the clip']);
      if (s.shared?.view.reference && s.source?.kind === 'link') refOpts.push(['link', 'The shared link\'s reference']);
      for (let k = 0; k < (s.track?.samples?.K ?? 0); k++) refOpts.push([String(k), `Sample #${k + 1}`]);
      if (!refOpts.length) refOpts.push(['gt', '— predict first, or load a long clip —']);
      fillSelect(el.reference, refOpts, String(st.reference));
    }),
    section(['manifest', 'track', 'status', 'editor', 'progress', 'predictNote', 'predictError'], (s) => {
      const m = s.manifest;
      const busy = s.status === 'loading' || s.status === 'sampling';
      el.predict.disabled = !m || !s.track || busy || s.editor.open;
      el.cancel.disabled = s.status !== 'sampling';
      show(el.progress, s.status === 'sampling');
      if (s.progress) {
        el.progressBar.style.width = `${(s.progress.step / Math.max(1, s.progress.steps)) * 100}%`;
        setText(el.progressText, `Denoising: step ${s.progress.step} / ${s.progress.steps}`);
      }
      setText(el.predictNote, s.predictNote ?? '');
      setError(el.predictError, s.predictError);
    }),
    section(['layout', 'track', 'showGt', 'manifest', 'selected', 'status', 'editor', 'share', 'shared', 'source', 'linkError'], (s) => {
      const m = s.manifest;
      const busy = s.status === 'loading' || s.status === 'sampling';
      const t = s.track;
      const sm = t?.samples;
      const src = s.source;
      // results
      for (const b of el.layout.querySelectorAll('button')) b.setAttribute('aria-pressed', String(b.dataset.layout === s.layout));
      el.showGt.checked = s.showGt;
      el.showGt.disabled = !t?.gt;
      show(el.metrics, !!t?.errors);
      if (t?.errors && m) {
        const e = t.errors;
        const cell = (v: string, cap: string) => {
          const d = document.createElement('div');
          d.className = 'metric';
          const b = document.createElement('b');
          b.textContent = v;
          const c = document.createElement('span');
          c.textContent = cap;
          d.append(b, c);
          return d;
        };
        const key = `${e.ade}|${e.fde}|${e.best}`;
        if (el.metrics.dataset.key !== key) {
          el.metrics.dataset.key = key;
          const part = m && t.gtFrames < t.N - t.H ? ` over ${(e.frames / m.fps).toFixed(2)} s` : '';
          el.metrics.replaceChildren(cell(`${e.ade.toFixed(3)} m`, `ADE${part} · best of ${e.perSample.length}`), cell(`${e.fde.toFixed(3)} m`, `FDE${part ? ` at ${(e.frames / m!.fps).toFixed(2)} s` : ''} · best of ${e.perSample.length}`), cell(`#${e.best + 1}`, 'closest sample'));
          el.metrics.title = 'L2 norm over the whole root-relative pose vector of a frame, in metres (the paper\'s protocol), against the real continuation.';
        }
        el.metrics.dataset.ade = String(e.ade);
        el.metrics.dataset.fde = String(e.fde);
      }
      setText(el.selection, selectionText(sm, s.selected));
      el.cont.disabled = !sm || busy || s.editor.open;
      setText(el.cont, s.selected !== null ? `Continue #${s.selected + 1} +${m ? (m.t_pred / m.fps).toFixed(0) : 2} s` : `Continue +${m ? (m.t_pred / m.fps).toFixed(0) : 2} s`);
      el.reset.disabled = !t || (!t.samples && t.continued === 0) || busy;
      // share, export, teaching view
      const canUse = canUseResults(s);
      el.share.disabled = !canUse;
      el.exportJson.disabled = !canUse;
      el.exportBvh.disabled = !canUse;
      el.exportVideo.disabled = !canUse || recording.active;
      setText(el.exportBvh, sm && s.selected !== null ? `BVH #${s.selected + 1}` : 'BVH');
      el.teach.disabled = !m || !t || busy || s.editor.open;
      const sh = s.share;
      const fresh = sh.of === (sm ?? null);
      show(el.shareBox, fresh && !!sh.url);
      if (fresh && sh.url) {
        if (el.shareUrl.value !== sh.url) el.shareUrl.value = sh.url;
        el.shareSize.dataset.bytes = String(sh.bytes);
        setText(el.shareSize, `Link: ${sizeText(sh.bytes)}${sh.note ? ` · ${sh.note}` : ''}`);
      } else if (el.shareUrl.value) el.shareUrl.value = '';
      setError(el.shareEncodeError, fresh ? sh.error : null);
      const linked = !!s.shared && src?.kind === 'link';
      show(el.sharedBox, linked);
      if (linked && s.shared) {
        const v = s.shared.view;
        setText(el.sharedText, `Opened from a link (${sizeText(s.shared.bytes)}): ${v.samples} sample${v.samples > 1 ? 's' : ''}, ${v.mode}${v.parts?.length ? ` (${v.parts.map(partLabel).join(', ')})` : ''}, ${v.steps} ${v.sampler.toUpperCase()} steps${gridSuffix(v.grid)}, seed ${v.seed}. ${sm?.origin === 'link' ? 'Decoded, not re-run.' : 'Re-sampled by this page.'}`);
      }
      el.resample.disabled = !linked || busy;
      show(el.linkError, !!s.linkError);
      setText(el.linkErrorText, s.linkError ?? '');
    }),
    section(['teach', 'progress'], (s) => {
      teach.render(s);
    }),
    section(['editor', 'editorError', 'track', 'webglError'], (s) => {
      const t = s.track;
      show(el.editorBar, s.editor.open);
      setError(el.editorError, s.editorError);
      for (const b of el.editorBar.querySelectorAll<HTMLButtonElement>('button[data-start="end"], button[data-start="frame"]')) b.disabled = !t;
      ($('editor-undo') as HTMLButtonElement).disabled = !s.editor.undo.length;
      setError(el.webglError, s.webglError);
      el.webglError.classList.remove('error');
    }),
    section(['status', 'track', 'progress'], (s) => {
      const t = s.track;
      const sm = t?.samples;
      const chip: Record<AppState['status'], string> = {
        loading: 'Loading the model…',
        ready: t ? 'Ready: press Predict' : 'Ready',
        sampling: s.progress ? `Sampling… ${s.progress.step}/${s.progress.steps}` : 'Sampling…',
        done: sm ? `${sm.K} samples · ${sm.mode}` : 'Done',
        error: 'Error',
      };
      setText(el.chip, chip[s.status]);
    }),
    section(['track', 'teach'], (s) => {
      const t = s.track;
      // timeline background: observed | continued | predicted
      const n = timelineLength(t, !!(s.teach.open && s.teach.data));
      el.timeline.max = String(Math.max(0, n - 1));
      const segKey = t ? `${t.observed}|${t.T}|${n}` : '';
      if (el.trackBg.dataset.key !== segKey) {
        el.trackBg.dataset.key = segKey;
        const segs: [number, string][] = t ? [[t.observed, '#f2a7b0'], [t.T - t.observed, '#9fd8b0'], [n - t.T, '#cdb3de']] : [];
        el.trackBg.replaceChildren(...segs.filter(([w]) => w > 0).map(([w, c]) => {
          const i = document.createElement('i');
          i.style.flex = String(w);
          i.style.background = c;
          return i;
        }));
      }
      el.timeline.disabled = !t;
    }),
  ];
  function render(s: AppState, prev: AppState | null): void {
    document.body.dataset.status = s.status;
    for (const sec of sections) if (!prev || sec.deps.some((k) => s[k] !== prev[k])) sec.draw(s);
  }

  store.subscribe((s, prev) => render(s, prev));
  render(store.get(), null);
  renderPlay();

  let lastTick = '';
  return {
    tick() {
      const s = store.get();
      const m = s.manifest, t = s.track;
      const f = Math.floor(playhead.frame);
      if (document.activeElement !== el.timeline || !(el.timeline as HTMLInputElement).matches(':active')) {
        if (el.timeline.value !== String(f)) el.timeline.value = String(f);
      }
      const key = `${f}|${t?.T}|${m?.fps}|${playhead.playing}`;
      if (key === lastTick) return;
      lastTick = key;
      if (!m || !t) return setText(el.time, '0.00 s');
      const phase = f < t.observed ? 'observed' : f < t.T ? 'continued' : t.samples ? 'predicted' : 'observed';
      setText(el.time, `${((f - (t.T - 1)) / m.fps >= 0 ? '+' : '')}${((f - (t.T - 1)) / m.fps).toFixed(2)} s · ${phase}`);
    },
  };
}

