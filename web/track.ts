/**
 * Pure functions between sources, tracks and samples (see state.ts for the
 * timeline model). World positions are [frames][J][3]; model space [frames][C].
 */
import { modelDims } from '../src/dims';
import type { Manifest } from '../src/manifest';
import { fromModelSpace, rootAt, toModelSpace } from '../src/pose';
import { predictionErrors } from './skeleton';
import type { Samples, Source, Track } from './state';

/** A track whose history is the source's observation window. */
export function trackFromSource(src: Source, m: Manifest): Track {
  const { J, H, N, F } = modelDims(m);
  const S = J * 3;
  const history = src.data.slice(src.start * S, (src.start + H) * S);
  const root = rootAt(history, H - 1, J);
  let floor = Infinity;
  for (let i = 2; i < history.length; i += 3) floor = Math.min(floor, history[i]);
  let gt: Float32Array | null = null;
  let gtModel: Float64Array | null = null;
  // the real continuation, as far as the clip goes (at most the F predicted frames)
  const G = Math.max(0, Math.min(F, src.frames - src.start - H));
  if (G > 0) {
    gtModel = toModelSpace(src.data, G, J, src.start + H);
    // shown with the root held where the predictions hold theirs
    gt = fromModelSpace(gtModel, G, J, root);
  }
  return { J, H, N, root, floor, history, T: H, observed: H, gt, gtModel, gtFrames: G, samples: null, errors: null, continued: 0 };
}

/** The observation of the next prediction: the last H history frames, model space. */
export function observedWindow(t: Track): Float64Array {
  return toModelSpace(t.history, t.H, t.J, t.T - t.H);
}

/** World positions of K samples [K][N][J][3], roots at the track's root. */
export function samplesToWorld(motion: Float64Array, K: number, t: Track): Float32Array {
  const C = 3 * (t.J - 1);
  const out = new Float32Array(K * t.N * t.J * 3);
  for (let k = 0; k < K; k++) out.set(fromModelSpace(motion, t.N, t.J, t.root, k * t.N * C), k * t.N * t.J * 3);
  return out;
}

export function withSamples(t: Track, s: Omit<Samples, 'world'>): Track {
  const world = samplesToWorld(s.motion, s.K, t);
  const errors = t.gtModel && t.continued === 0 ? predictionErrors(s.motion, s.K, t.N, 3 * (t.J - 1), t.H, t.gtModel, t.gtFrames) : null;
  return { ...t, samples: { ...s, world }, errors };
}

/** Append sample k's predicted frames to the history; the samples are gone until the next prediction. */
export function continueWith(t: Track, k: number): Track {
  if (!t.samples) return t;
  const S = t.J * 3, F = t.N - t.H;
  const history = new Float32Array((t.T + F) * S);
  history.set(t.history);
  const from = (k * t.N + t.H) * S;
  history.set(t.samples.world.subarray(from, from + F * S), t.T * S);
  return { ...t, history, T: t.T + F, samples: null, errors: null, gt: null, gtModel: null, gtFrames: 0, continued: t.continued + 1 };
}

/** World pose [J][3] shown at timeline frame f for sample k (or the history when f is before the samples). */
export function poseAt(t: Track, f: number, k: number | null): Float32Array {
  const S = t.J * 3;
  const off = t.T - t.H;
  if (t.samples && k !== null && f >= t.T) {
    const i = Math.min(t.N - 1, f - off);
    return t.samples.world.slice((k * t.N + i) * S, (k * t.N + i + 1) * S);
  }
  const i = Math.max(0, Math.min(t.T - 1, f));
  return t.history.slice(i * S, (i + 1) * S);
}
