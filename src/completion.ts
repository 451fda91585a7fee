/**
 * DCT-completion (HumanMAC Eq. 5-7): what is known, where, and how it is
 * merged into a sample. Port of export/diffusion.py `completion_inputs`.
 *
 * A mask is [N][C] (1 = known). Merging in time and projecting back,
 *   y' = D_L (M * idct(a) + (1 - M) * idct(y)),
 * equals, channel by channel, y' = y + P_c (a - y) with the L x L matrix
 * P_c = D_L diag(m_c) D_L^T, where m_c is channel c's column of the mask. Masks
 * have few distinct columns (observation, switch, all-known), so the merge costs
 * L x L per channel instead of two N x L transforms.
 */
import { type Dct } from './dct';

export type Mode = 'predict' | 'switch' | 'control';
export const MODES: Mode[] = ['predict', 'switch', 'control'];

export interface CompletionInputs {
  /** Known motion [N][C]. */
  known: Float64Array;
  mask: Float64Array;
  /** Switch only: the observation mask, used once t <= late_t. */
  lateMask?: Float64Array;
}

export interface CompletionOptions {
  mode: Mode;
  /** Switch: target frames [M][C], held at the end of the window. */
  target?: ArrayLike<number>;
  /** Control: reference motion [N][C] for the controlled joints. */
  reference?: ArrayLike<number>;
  /** Control: joint-group names. */
  parts?: string[];
  /** Joint groups: root-less joint indices. */
  groups?: Record<string, number[]>;
}

export function padObservation(obs: ArrayLike<number>, H: number, N: number, C: number): Float64Array {
  const out = new Float64Array(N * C);
  for (let i = 0; i < N; i++) {
    const src = Math.min(i, H - 1) * C;
    for (let c = 0; c < C; c++) out[i * C + c] = obs[src + c];
  }
  return out;
}

export function completionInputs(obs: ArrayLike<number>, H: number, N: number, C: number, opt: CompletionOptions): CompletionInputs {
  if (obs.length !== H * C) throw new RangeError(`observation must be ${H} x ${C} values, got ${obs.length}`);
  const known = padObservation(obs, H, N, C);
  const mask = new Float64Array(N * C);
  mask.fill(1, 0, H * C);
  if (opt.mode === 'predict') return { known, mask };
  if (opt.mode === 'switch') {
    const tg = opt.target;
    if (!tg || tg.length % C !== 0 || tg.length === 0 || tg.length / C > N - H) {
      throw new RangeError(`switch needs a target of 1..${N - H} frames of ${C} values`);
    }
    const M = tg.length / C;
    const gap = N - M - H;
    const a = (H - 1) * C;
    for (let g = 1; g <= gap; g++) {
      const w = g / (gap + 1);
      for (let c = 0; c < C; c++) known[(H - 1 + g) * C + c] = obs[a + c] * (1 - w) + tg[c] * w;
    }
    for (let i = 0; i < M; i++) for (let c = 0; c < C; c++) known[(N - M + i) * C + c] = tg[i * C + c];
    const lateMask = mask.slice();
    mask.fill(1, (N - M) * C);
    return { known, mask, lateMask };
  }
  if (opt.mode === 'control') {
    const ref = opt.reference;
    if (!ref || ref.length !== N * C) throw new RangeError(`control needs a reference motion of ${N} x ${C} values`);
    const parts = opt.parts ?? [];
    if (!parts.length) throw new RangeError('control needs at least one body part');
    for (const p of parts) {
      const joints = opt.groups?.[p];
      if (!joints) throw new RangeError(`unknown body part "${p}"; known: ${Object.keys(opt.groups ?? {}).join(', ')}`);
      for (const j of joints) {
        for (let i = 0; i < N; i++) {
          for (let d = 0; d < 3; d++) {
            known[i * C + 3 * j + d] = ref[i * C + 3 * j + d];
            mask[i * C + 3 * j + d] = 1;
          }
        }
      }
    }
    for (let i = 0; i < H * C; i++) known[i] = obs[i];
    return { known, mask };
  }
  throw new RangeError(`unknown mode "${(opt as { mode: string }).mode}"; valid: ${MODES.join(', ')}`);
}

/** Per-channel projections of one mask: proj[c] indexes into mats (L x L each). */
export interface MaskProjection {
  L: number;
  C: number;
  mats: Float64Array[];
  /** Index into mats for each channel, or -1 when the channel is all-known (P = I), -2 when nothing is known (P = 0). */
  index: Int32Array;
}

export function projectMask(d: Dct, mask: ArrayLike<number>, C: number): MaskProjection {
  const { N, L, fwd } = d;
  const keys = new Map<string, number>();
  const mats: Float64Array[] = [];
  const index = new Int32Array(C);
  for (let c = 0; c < C; c++) {
    let ones = 0;
    let key = '';
    for (let i = 0; i < N; i++) {
      const m = mask[i * C + c];
      if (m !== 0 && m !== 1) throw new RangeError('mask values must be 0 or 1');
      ones += m;
      key += m ? '1' : '0';
    }
    if (ones === N) { index[c] = -1; continue; }
    if (ones === 0) { index[c] = -2; continue; }
    let k = keys.get(key);
    if (k === undefined) {
      const P = new Float64Array(L * L);
      for (let a = 0; a < L; a++) {
        for (let b = 0; b < L; b++) {
          let s = 0;
          for (let i = 0; i < N; i++) if (key.charCodeAt(i) === 49) s += fwd[a * N + i] * fwd[b * N + i];
          P[a * L + b] = s;
        }
      }
      k = mats.length;
      mats.push(P);
      keys.set(key, k);
    }
    index[c] = k;
  }
  return { L, C, mats, index };
}

/**
 * y <- y + P_c (a - y), in place, for one spectrum [L][C] at offset `o`. The channels that share a
 * projection are done together, channel innermost (contiguous in memory); each output sums
 * P[l][m] (a - y)[m] over m in the same order as a per-channel product would.
 */
export function mergeSpectrum(p: MaskProjection, y: Float64Array, a: ArrayLike<number>, o: number, ao = o): void {
  const { L, C, mats } = p;
  const g = groupsOf(p);
  for (let gi = 0; gi < g.length; gi++) {
    const { k, channels } = g[gi];
    const nc = channels.length;
    if (k === -2) continue;
    if (k === -1) {
      for (let l = 0; l < L; l++) for (let q = 0; q < nc; q++) { const c = channels[q]; y[o + l * C + c] = a[ao + l * C + c]; }
      continue;
    }
    const P = mats[k];
    const d = scratch(L * nc, 0), s = scratch(nc, 1);
    for (let m = 0; m < L; m++) for (let q = 0; q < nc; q++) { const c = channels[q]; d[m * nc + q] = a[ao + m * C + c] - y[o + m * C + c]; }
    for (let l = 0; l < L; l++) {
      const row = l * L;
      for (let q = 0; q < nc; q++) s[q] = 0;
      for (let m = 0; m < L; m++) {
        const w = P[row + m], dm = m * nc;
        for (let q = 0; q < nc; q++) s[q] += w * d[dm + q];
      }
      for (let q = 0; q < nc; q++) y[o + l * C + channels[q]] += s[q];
    }
  }
}

interface ChannelGroup {
  /** The projection's index (mats), or -1 / -2 as in MaskProjection.index. */
  k: number;
  channels: Int32Array;
}

const GROUPS = new WeakMap<MaskProjection, ChannelGroup[]>();

/** The channels of a projection grouped by the matrix they use (cached per projection). */
function groupsOf(p: MaskProjection): ChannelGroup[] {
  let g = GROUPS.get(p);
  if (g) return g;
  const by = new Map<number, number[]>();
  for (let c = 0; c < p.C; c++) {
    const k = p.index[c];
    let list = by.get(k);
    if (!list) by.set(k, (list = []));
    list.push(c);
  }
  g = [...by].map(([k, ch]) => ({ k, channels: Int32Array.from(ch) }));
  GROUPS.set(p, g);
  return g;
}

const SCRATCH: Float64Array[] = [new Float64Array(0), new Float64Array(0)];

/** A reusable buffer of at least n values (slot 0 or 1); the merge is synchronous, so sharing is safe. */
function scratch(n: number, slot: number): Float64Array {
  if (SCRATCH[slot].length < n) SCRATCH[slot] = new Float64Array(n);
  return SCRATCH[slot];
}
