/** Effects of share links: encode the view into a link, open a link (model, decode, restore). */
import { gridSuffix } from '../src/grid';
import { ShareError, decodeShare, encodeShare, readShareHeader, shareUrl } from '../src/share/codec';
import { type App, errorText } from './app';
import { cancelJob } from './jobs';
import type { Manifest } from '../src/manifest';
import { loadModel, manifestOf, sameSkeletonAs, useDefaultModel, workerManifest } from './models';
import { useDefaultSource } from './observation';
import { restoreShared, sharedViewOf } from './share';
import { CLOSED_EDITOR, CLOSED_TEACH, playhead, rememberSource } from './state';

/** Encode the samples on screen into a link; show it, copy it when the browser allows. */
export function shareView(app: App): void {
  const { store } = app;
  const s = store.get();
  const m = s.manifest;
  const sm = s.track?.samples ?? null;
  const fail = (error: string) => store.set({ share: { url: null, bytes: 0, of: sm, note: null, error } });
  if (!m || !sm || s.status === 'sampling' || s.status === 'loading') return;
  const view = sharedViewOf(s);
  if (typeof view === 'string') return fail(view);
  let payload: string;
  try {
    payload = encodeShare(view, m);
  } catch (e) {
    return fail(e instanceof ShareError ? `Cannot make a link: ${e.message}` : `Cannot make a link: ${errorText(e)}`);
  }
  const url = shareUrl(location.href, payload);
  const bytes = new TextEncoder().encode(url).length;
  store.set({ share: { url, bytes, of: sm, note: null, error: null } });
  const noted = (note: string) => {
    if (store.get().share.url === url) store.set((st) => ({ share: { ...st.share, note } }));
  };
  try {
    const clip = navigator.clipboard;
    if (!clip?.writeText) {
      noted('Select the link and copy it.');
      return;
    }
    clip.writeText(url).then(
      () => noted('Copied to the clipboard.'),
      () => noted('Select the link and copy it (the browser did not allow copying).'),
    );
  } catch {
    noted('Select the link and copy it.');
  }
}

const within = (p: Promise<void>, ms: number) => Promise.race([p, new Promise<void>((r) => setTimeout(r, ms))]);

function linkFailed(e: unknown, first: boolean): string {
  const why = (e instanceof ShareError ? e.message : errorText(e)).replace(/[\s.]+$/, '');
  return `Could not open the shared link: ${why}${/[?!]$/.test(why) ? '' : '.'} ${first ? 'The app opened its default view instead.' : 'The current view is unchanged.'}`;
}

/**
 * Open a share link: decode it against the manifest of the model it names and
 * show its samples at once, without running the model; when the link is for
 * a model other than the one loaded, that model then loads behind the samples
 * (for Re-sample and new predictions). Any failure leaves a banner and the
 * default (or current) view.
 */
export async function openLink(app: App, payload: string, first: boolean): Promise<void> {
  const { store } = app;
  let header;
  try {
    header = readShareHeader(payload);
  } catch (e) {
    store.set({ linkError: linkFailed(e, first) });
    if (first) await useDefaultModel(app);
    return;
  }
  const s = store.get();
  const entry = s.models.find((x) => x.id === header.modelId);
  if (!entry) {
    const have = s.models.map((x) => x.id).join(', ');
    store.set({ linkError: `Could not open the shared link: it is for the model “${header.modelId}”, which this app does not have (it has ${have}). ${first ? 'The app opened its default view instead.' : 'The current view is unchanged.'}` });
    if (first) await useDefaultModel(app);
    return;
  }
  cancelJob(app, 'predict');
  const switched = s.modelId !== entry.id || !s.manifest;
  let m: Manifest;
  try {
    m = switched ? await manifestOf(entry) : s.manifest!;
  } catch (e) {
    store.set({ linkError: `Could not open the shared link: the model ${entry.label} did not load (${errorText(e)}). ${first ? 'The app opened its default view instead.' : 'The current view is unchanged.'}` });
    if (first) await useDefaultModel(app);
    return;
  }
  const t0 = performance.now();
  let view, r;
  try {
    view = decodeShare(payload, m);
    r = restoreShared(view, m, performance.now() - t0);
  } catch (e) {
    store.set({ linkError: linkFailed(e, first) });
    if (first) await useDefaultModel(app);
    return;
  }
  cancelJob(app, 'teach');
  const prev = store.get().manifest;
  const samples = view.samples;
  store.set((st) => ({
    ...(switched
      ? {
        manifest: m, modelId: entry.id, status: 'loading' as const,
        // a remembered file, pose or link belongs to its skeleton
        recent: rememberSource(prev && sameSkeletonAs(prev, m) ? st.recent : { file: null, pose: null, link: null }, r.source),
      }
      : { status: 'done' as const, recent: rememberSource(st.recent, r.source) }),
    source: r.source, sourceError: null, track: r.track, selected: null, progress: null, predictError: null,
    settings: { ...st.settings, ...r.settings }, target: r.target,
    editor: CLOSED_EDITOR,
    shared: { view, bytes: new TextEncoder().encode(location.href).length }, linkError: null, teach: CLOSED_TEACH,
    predictNote: `Shared view: ${samples} sample${samples > 1 ? 's' : ''} (${view.mode}, ${view.steps} ${view.sampler.toUpperCase()} steps${gridSuffix(view.grid)}, seed ${view.seed}) decoded from the link, not re-run.`,
  }));
  playhead.frame = 0;
  playhead.playing = true;
  // the frame after the next one: the samples are on screen (bench/app-load.mjs, tests/e2e/host.test.mjs read this mark)
  const drawn = new Promise<void>((res) => requestAnimationFrame(() => requestAnimationFrame(() => {
    performance.mark('link-samples-drawn');
    res();
  })));
  if (!switched) return;
  // the model's download and start-up (worker threads) begin once the samples are drawn, not competing with that first draw
  await within(drawn, 1000);
  if (await loadModel(app, entry.id, { keepView: true })) return;
  if (store.get().manifest !== m) return; // something else replaced the view meanwhile
  const had = workerManifest();
  if (had && had !== m) {
    // the worker still runs the previous model: its view comes back, the link's samples (another model's) go
    store.set((st) => ({
      manifest: had, modelId: had.id,
      settings: { ...st.settings, steps: had.default_steps, sampler: had.default_sampler, grid: had.default_grid ?? 'uniform', mode: 'predict', parts: [], reference: 'gt' },
      linkError: `The shared link's samples were shown, but its model ${entry.label} did not load; back to ${had.id}.`,
    }));
    await useDefaultSource(app);
  }
  // no model at all: the link's samples stay on screen and the model's error says why it did not load
}
