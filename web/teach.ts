/**
 * The teaching view: one traced sampling (web/worker.ts records every step),
 * shown step by step. The 3D viewer draws four skeletons of sample #1 side by
 * side (view.ts asks `teachPoses`): the noisy observation branch (Eq. 5), the
 * denoised branch (Eq. 6), the merged sample (Eq. 7) and the x0 estimate. This
 * file also draws the panel's 2D canvases: the mask over frames x joints and
 * the DCT spectra of x and x0 as heat maps. Text goes through textContent.
 * The maths (branches, masks) is in src/teach.ts.
 */
import { fromModelSpace } from '../src/pose';
import { type BranchKey, maskAt, teachBranches } from '../src/teach';
import type { AppState, Store, TeachData } from './state';

export const BRANCHES = [
  { key: 'known', short: 'Noisy observation', eq: 'Eq. 5', caption: 'Noisy observation (Eq. 5): the known frames, noised to the current step so they match the sample\'s noise level.' },
  { key: 'unknown', short: 'Denoised sample', eq: 'Eq. 6', caption: 'Denoised sample (Eq. 6): the sample after one denoising step of the network (DDIM or DPM-Solver++), before the known part is put back.' },
  { key: 'merged', short: 'Merged', eq: 'Eq. 7', caption: 'Merged (Eq. 7): known frames from the left, the rest from the sample, projected back onto the first L DCT coefficients.' },
  { key: 'x0', short: 'x0 estimate', eq: 'network output', caption: 'x0 estimate: what the network thinks the clean motion is at this step (with the model\'s x0 clipping, joints beyond the skeleton\'s reach pulled back in).' },
] as const satisfies readonly { key: BranchKey; short: string; eq: string; caption: string }[];

let poseMemo: { d: TeachData; step: number; out: Float32Array[] } | null = null;

/** World positions [N][J][3] of the four branches (in BRANCHES order), roots at the observation's last root. */
export function teachPoses(d: TeachData, step: number): Float32Array[] {
  if (poseMemo && poseMemo.d === d && poseMemo.step === step) return poseMemo.out;
  const b = teachBranches(d, step);
  const out = BRANCHES.map(({ key }) => fromModelSpace(b[key], d.N, d.J, d.root));
  poseMemo = { d, step, out };
  return out;
}

const COLORS = { free: [236, 239, 243], obs: [214, 40, 57], target: [240, 140, 26], part: [35, 162, 77] } as const;

/** Frames (columns) x joints (rows, root-less), coloured by why each is known. */
export function drawMask(canvas: HTMLCanvasElement, d: TeachData, step: number): void {
  const { N, H, C } = d;
  const rows = C / 3;
  if (canvas.width !== N || canvas.height !== rows) {
    canvas.width = N;
    canvas.height = rows;
  }
  const g = canvas.getContext('2d');
  if (!g) return;
  const img = g.createImageData(N, rows);
  const { mask } = maskAt(d, step);
  for (let j = 0; j < rows; j++) {
    for (let f = 0; f < N; f++) {
      const known = mask[f * C + 3 * j] === 1;
      const c = !known ? COLORS.free : f < H ? COLORS.obs : d.mode === 'switch' ? COLORS.target : COLORS.part;
      const o = (j * N + f) * 4;
      img.data[o] = c[0];
      img.data[o + 1] = c[1];
      img.data[o + 2] = c[2];
      img.data[o + 3] = 255;
    }
  }
  g.putImageData(img, 0, 0);
}

/** A spectrum [L][C] as a heat map, rows = DCT coefficients, columns = channels; blue < 0 < red, signed square-root scale. Returns the scale (max |value|). */
export function drawSpectrum(canvas: HTMLCanvasElement, spec: ArrayLike<number>, L: number, C: number): number {
  if (canvas.width !== C || canvas.height !== L) {
    canvas.width = C;
    canvas.height = L;
  }
  const g = canvas.getContext('2d');
  let max = 0;
  for (let i = 0; i < L * C; i++) max = Math.max(max, Math.abs(spec[i]));
  if (!g) return max;
  const img = g.createImageData(C, L);
  for (let i = 0; i < L * C; i++) {
    const v = max > 0 ? spec[i] / max : 0;
    const a = Math.sqrt(Math.abs(v));
    const o = i * 4;
    // white at 0, red (+) / blue (-) at full scale
    const [r, gg, b] = v >= 0 ? [255, 255 - 200 * a, 255 - 215 * a] : [255 - 215 * a, 255 - 170 * a, 255];
    img.data[o] = r;
    img.data[o + 1] = gg;
    img.data[o + 2] = b;
    img.data[o + 3] = 255;
  }
  g.putImageData(img, 0, 0);
  return max;
}

export interface TeachActions {
  openTeach(): void;
  closeTeach(): void;
  teachStep(i: number): void;
  teachPlay(on: boolean): void;
}

const $ = <T extends HTMLElement = HTMLElement>(id: string): T => {
  const el = document.getElementById(id);
  if (!el) throw new Error(`#${id} is missing from index.html`);
  return el as T;
};

/** The panel (index.html #teach-panel): DOM events -> actions, state -> DOM and canvases. */
export function bindTeach(store: Store, actions: TeachActions): { render(s: AppState): void } {
  const el = {
    panel: $('teach-panel'), close: $('teach-close'), status: $('teach-status'), error: $('teach-error'), body: $('teach-body'),
    step: $<HTMLInputElement>('teach-step'), play: $<HTMLButtonElement>('teach-play'), stepText: $('teach-step-text'),
    branches: $('teach-branches'), mask: $<HTMLCanvasElement>('teach-mask'), maskText: $('teach-mask-text'),
    specX: $<HTMLCanvasElement>('teach-spec-x'), specX0: $<HTMLCanvasElement>('teach-spec-x0'), specXText: $('teach-spec-x-text'), specX0Text: $('teach-spec-x0-text'),
  };
  el.branches.replaceChildren(...BRANCHES.map((b, i) => {
    const li = document.createElement('li');
    const n = document.createElement('b');
    n.textContent = `${i + 1}`;
    li.append(n, document.createTextNode(` ${b.caption}`));
    return li;
  }));
  el.close.addEventListener('click', () => actions.closeTeach());
  el.step.addEventListener('input', () => actions.teachStep(Number(el.step.value)));
  el.play.addEventListener('click', () => actions.teachPlay(!store.get().teach.playing));

  let drawn: { d: TeachData | null; step: number } = { d: null, step: -1 };
  return {
    render(s) {
      const tc = s.teach;
      el.panel.hidden = !tc.open;
      if (!tc.open) return;
      const d = tc.data;
      el.status.textContent = tc.busy
        ? (s.progress ? `Sampling with every step recorded… ${s.progress.step} / ${s.progress.steps}` : 'Sampling with every step recorded…')
        : d ? `One ${d.sampler.toUpperCase()} run${d.grid !== 'uniform' ? ` on the ${d.grid} time grid` : ''} of sample #1 (seed ${d.seed}, ${d.mode}${d.mode === 'control' && d.parts.length ? `: ${d.parts.join(', ')}` : ''}); ${d.index.length} of ${d.steps} steps recorded. The skeletons over the timeline, left to right:` : '';
      el.error.hidden = !tc.error;
      el.error.textContent = tc.error ?? '';
      el.body.hidden = !d;
      if (!d) return;
      const S = d.index.length;
      const i = Math.max(0, Math.min(S - 1, tc.step));
      el.step.max = String(S - 1);
      if (el.step.value !== String(i)) el.step.value = String(i);
      el.play.classList.toggle('paused', !tc.playing);
      el.play.setAttribute('aria-pressed', String(tc.playing));
      if (drawn.d === d && drawn.step === i) return;
      drawn = { d, step: i };
      const { late } = maskAt(d, i);
      el.stepText.textContent = `Step ${d.index[i] + 1} / ${d.steps}: noise level t = ${d.t[i]} → ${d.tPrev[i]}`;
      drawMask(el.mask, d, i);
      el.maskText.textContent = d.mode === 'switch'
        ? `Known (coloured) frames × joints: observation (red) and the target pose (orange)${late ? `; from t ≤ ${d.lateT} the target is released so the end can settle naturally` : `, held while t > ${d.lateT}`}.`
        : d.mode === 'control'
          ? 'Known (coloured) frames × joints: observation (red) and the controlled parts over the whole window (green).'
          : 'Known (coloured) frames × joints: the observed frames (red); the model fills in the rest.';
      const LC = d.L * d.C, o = i * d.K * LC;
      const mx = drawSpectrum(el.specX, d.x.subarray(o, o + LC), d.L, d.C);
      const m0 = drawSpectrum(el.specX0, d.x0.subarray(o, o + LC), d.L, d.C);
      el.specXText.textContent = `Sample x (after merging), ${d.L} DCT coefficients (rows, low frequency at the top) × ${d.C} channels; largest |value| ${mx.toFixed(2)}.`;
      el.specX0Text.textContent = `x0 estimate, same layout; largest |value| ${m0.toFixed(2)}. Noise fades from the high rows first.`;
    },
  };
}
