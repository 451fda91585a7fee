/**
 * Share links in the app: the current view as a `SharedView` for
 * src/share/codec.ts, and a decoded view back into a source, a track with its
 * samples and the settings that made them (a view without a grid is on the
 * uniform one). No DOM here; the codec validates everything a link holds, and
 * nothing from a link is ever used as markup.
 */
import { modelDims } from '../src/dims';
import type { Manifest } from '../src/manifest';
import { fromModelSpace, rootAt, toModelSpace } from '../src/pose';
import { modelContext, motionOfSpectra } from '../src/predict';
import { rigidAtEnd } from '../src/rigid';
import { samplingConfig, withDefaults } from '../src/sampling';
import type { SharedView } from '../src/share/codec';
import type { AppState, Samples, Settings, Source, Track } from './state';
import { trackFromSource, withSamples } from './track';

/** The view to encode, or why there is none. */
export function sharedViewOf(s: AppState): SharedView | string {
  const m = s.manifest, t = s.track, sm = t?.samples;
  if (!m || !t || !sm) return 'Predict first: a link holds the samples on screen.';
  const C = m.channels;
  const S = t.J * 3;
  const view: SharedView = {
    modelId: m.id,
    modelSha256: m.sha256,
    ...samplingConfig(sm),
    parts: undefined, // carried in control mode only (below)
    // the observation window the samples continue (their root is its last root)
    observation: t.history.slice((t.T - t.H) * S, t.T * S),
    spectra: sm.spectra,
    ...(sm.rigid && rigidAtEnd(sm.rigid) ? { rigidEnd: true } : {}),
    ...(sm.heldExact && sm.mode === 'control' ? { heldExact: true } : {}),
  };
  if (sm.mode === 'switch') {
    if (!sm.target) return 'These switch samples have no target to share.';
    view.target = sm.target;
    view.switchFrames = sm.target.length / C;
  } else if (sm.mode === 'control') {
    if (!sm.reference || !sm.parts.length) return 'These control samples have no reference to share.';
    view.parts = sm.parts.slice();
    view.reference = sm.reference;
  }
  return view;
}

export interface Restored {
  source: Source;
  track: Track;
  settings: Partial<Settings>;
  /** The switch target pose [J][3] world (root at the track root), for the ghost and the editor. */
  target: Float32Array | null;
}

/** Decoded link -> what the app shows: samples from the spectra (no model run), roots at the last observed root. */
export function restoreShared(view: SharedView, m: Manifest, ms = 0): Restored {
  const { J, H, C } = modelDims(m);
  const source: Source = { kind: 'link', label: 'Shared link', frames: H, data: view.observation.slice(), start: 0, note: `${view.samples} sample${view.samples > 1 ? 's' : ''} decoded from a share link` };
  const base = trackFromSource(source, m);
  // the samples the link's spectra stand for: made rigid at the end when the link says so
  const window = { observed: toModelSpace(view.observation, H, J), target: view.target, reference: view.reference };
  const motion = motionOfSpectra(modelContext(m), view.spectra, view.samples, window, view.mode, view.parts, view.rigidEnd ? 'end' : 'off', !!view.heldExact);
  const config = withDefaults(view);
  const samples: Omit<Samples, 'world'> = {
    ...config, K: view.samples, motion, spectra: view.spectra.slice(), conditioned: true, origin: 'link', ms,
    ...(view.rigidEnd ? { rigid: 'end' as const } : {}),
    ...(view.heldExact ? { heldExact: true } : {}),
    target: view.target?.slice(), reference: view.reference?.slice(),
  };
  const track = withSamples(base, samples);
  const root = rootAt(view.observation, H - 1, J);
  const target = view.target ? fromModelSpace(view.target.subarray(0, C), 1, J, root) : null;
  const settings: Partial<Settings> = { ...samplingConfig(config), reference: view.reference ? 'link' : 'gt', rigid: !!view.rigidEnd };
  if (view.switchFrames !== undefined) settings.switchFrames = view.switchFrames;
  else if (view.target) settings.switchFrames = view.target.length / C;
  return { source, track, settings, target };
}

/** "9.8 kB (9,812 bytes)". */
export function sizeText(bytes: number): string {
  return `${bytes < 1000 ? `${bytes} bytes` : `${(bytes / 1000).toFixed(1)} kB (${bytes.toLocaleString('en-US')} bytes)`}`;
}
