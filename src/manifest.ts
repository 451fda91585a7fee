/**
 * Model manifest (public/models/<id>.json), written by export/onnx_export.py.
 * `parseManifest` validates untrusted JSON and names the first field that is wrong.
 */
import { RIGID_MODES, type RigidMode, isRigidMode } from './rigid';
import { gridStepsError, isGrid, maxGridSteps } from './grid';
import { oneLine } from './message';
import { type GridKind, GRIDS } from './schedule';

export interface Skeleton {
  /** Joint names, root first (index 0). */
  joints: string[];
  /** Parent of each joint, -1 for the root. */
  parents: number[];
  /** Body parts for control: indices into the root-less joints (joint j -> j - 1). */
  groups: Record<string, number[]>;
}

export interface MetricRow {
  sampler: string;
  grid?: string;
  steps: number;
  samples: number;
  windows: number;
  every: number;
  APD: number;
  ADE: number;
  FDE: number;
  MMADE: number;
  MMFDE: number;
  command: string;
  [k: string]: unknown;
}

export interface Manifest extends Skeleton {
  format: number;
  id: string;
  onnx: string;
  sha256: string;
  bytes: number;
  dataset: string;
  fps: number;
  t_his: number;
  t_pred: number;
  n_pre: number;
  channels: number;
  noise_steps: number;
  schedule: { kind: 'cosine'; s: number };
  mod_test: number;
  /** How mod_test applies: per window (sampling call) as the reference does, or as the share of each window's samples that is conditioned (predict.ts condSamples); absent = 'window'. */
  cond_per?: 'window' | 'sample';
  switch_frames: number;
  late_t: number;
  default_steps: number;
  default_sampler: 'ddim' | 'dpmpp';
  /** Time grid of the default steps; absent means 'uniform' (the reference DDIM grid). */
  default_grid?: GridKind;
  params: number;
  /** Mean bone length of each joint to its parent in metres (root: 0), if known. */
  bone_lengths?: number[];
  /** Pose-space x0 clipping margin (x0clip.ts): joints kept within x0_clip x their bone chain from the root; absent = off. */
  x0_clip?: number;
  /** Where sampling keeps the bones at the observed lengths (rigid.ts): 'end', 'x0', 'both' or 'off'; absent = off. */
  rigid?: RigidMode;
  training?: Record<string, unknown>;
  metrics?: MetricRow[];
  variants?: { id: string; onnx: string; sha256: string; bytes: number; dtype: string }[];
  /** Set on a variant (export/quantize.py): the id of the fp32 model it was made from. */
  variant_of?: string;
  dtype?: string;
}

export const MANIFEST_FORMAT = 1;

export class ManifestError extends Error {
  constructor(message: string) {
    super(message);
    this.name = 'ManifestError';
  }
}

function isInt(v: unknown): v is number {
  return typeof v === 'number' && Number.isInteger(v);
}

/** Skeletons of the datasets in docs/REFERENCE.md: a manifest naming one must carry it exactly. */
export const KNOWN_SKELETONS: Readonly<Record<string, { joints: readonly string[]; parents: readonly number[] }>> = {
  h36m: {
    joints: ['Hip', 'RHip', 'RKnee', 'RFoot', 'LHip', 'LKnee', 'LFoot', 'Spine', 'Thorax', 'Neck', 'Head', 'LShoulder', 'LElbow', 'LWrist', 'RShoulder', 'RElbow', 'RWrist'],
    parents: [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15],
  },
  humaneva: {
    joints: ['Pelvis', 'Thorax', 'LShoulder', 'LElbow', 'LWrist', 'RShoulder', 'RElbow', 'RWrist', 'LHip', 'LKnee', 'LAnkle', 'RHip', 'RKnee', 'RAnkle', 'Head'],
    parents: [-1, 0, 1, 2, 3, 1, 5, 6, 0, 8, 9, 0, 11, 12, 1],
  },
};

/** Ranges of the integer fields (inclusive); n_pre, switch_frames and late_t are also checked against other fields. */
export const MANIFEST_RANGES = {
  bytes: [1, 2_000_000_000],
  fps: [1, 1000],
  t_his: [1, 1000],
  t_pred: [1, 1000],
  n_pre: [1, 2000],
  channels: [3, 3000],
  noise_steps: [2, 100_000],
  switch_frames: [1, 1000],
  late_t: [0, 100_000],
  default_steps: [0, 100_000],
  params: [0, 10_000_000_000],
} as const;

/** Longest bone a manifest may give, metres. */
export const MAX_BONE_LENGTH = 2;

const show = (v: unknown): string => {
  let s: string;
  try {
    s = v === undefined ? 'nothing' : JSON.stringify(v) ?? String(v);
  } catch {
    s = String(v);
  }
  return s.length > 40 ? `${s.slice(0, 37)}...` : s;
};

/** Validate a parsed JSON value as a manifest; throws ManifestError naming the manifest and the field. */
export function parseManifest(raw: unknown, source = 'manifest'): Manifest {
  const fail = (msg: string): never => {
    throw new ManifestError(oneLine(`model manifest ${source}: ${msg}`));
  };
  if (typeof raw !== 'object' || raw === null || Array.isArray(raw)) fail('not a JSON object');
  const m = raw as Record<string, unknown>;
  if (m.format !== MANIFEST_FORMAT) fail(`unsupported format ${show(m.format)} (this app reads format ${MANIFEST_FORMAT})`);
  for (const k of ['id', 'onnx', 'sha256', 'dataset']) {
    if (typeof m[k] !== 'string' || !(m[k] as string).length || (m[k] as string).length > 200) fail(`field "${k}" must be a non-empty string (at most 200 characters), got ${show(m[k])}`);
  }
  if (!/^[0-9a-f]{64}$/.test(m.sha256 as string)) fail('field "sha256" must be 64 lowercase hex digits');
  if (!/^[A-Za-z0-9][A-Za-z0-9._-]*\.onnx$/.test(m.onnx as string)) fail(`field "onnx" must be a file name beside the manifest ending in .onnx (letters, digits, . _ -), got ${show(m.onnx)}`);
  for (const [k, [lo, hi]] of Object.entries(MANIFEST_RANGES)) {
    if (k === 'params' && m[k] === undefined) continue;
    if (!isInt(m[k]) || (m[k] as number) < lo || (m[k] as number) > hi) {
      fail(k === 'noise_steps' ? `field "noise_steps" must be an integer >= 2 (at most ${hi}), got ${show(m[k])}` : `field "${k}" must be an integer in [${lo}, ${hi}], got ${show(m[k])}`);
    }
  }
  const joints = m.joints, parents = m.parents;
  if (!Array.isArray(joints) || joints.length < 2 || joints.length > 100 || !joints.every((j) => typeof j === 'string' && j.length > 0 && j.length <= 64)) {
    fail('field "joints" must be a list of 2 to 100 names (1 to 64 characters each)');
  }
  if (new Set(joints as string[]).size !== (joints as string[]).length) fail('field "joints" has a name twice');
  const J = (joints as string[]).length;
  if (!Array.isArray(parents) || parents.length !== J) fail(`field "parents" must have one entry per joint (${J})`);
  (parents as unknown[]).forEach((p, i) => {
    if (!isInt(p) || (i === 0 ? p !== -1 : p < 0 || p >= i)) fail(`field "parents"[${i}] = ${show(p)} is not a valid parent`);
  });
  const known = KNOWN_SKELETONS[m.dataset as string];
  if (known) {
    if (J !== known.joints.length || known.joints.some((n, i) => n !== (joints as string[])[i])) fail(`field "joints" must be the ${m.dataset} skeleton (${known.joints.join(', ')})`);
    const bad = known.parents.findIndex((p, i) => p !== (parents as number[])[i]);
    if (bad >= 0) fail(`field "parents"[${bad}] = ${show((parents as number[])[bad])} does not match the ${m.dataset} skeleton (${known.parents[bad]})`);
  } else if (J > 3 && (parents as number[]).every((p) => p <= 0)) {
    fail('field "parents": every joint hangs from the root (a skeleton has chains)');
  }
  if ((m.channels as number) !== 3 * (J - 1)) fail(`field "channels" (${m.channels}) must be 3 x (joints - 1) = ${3 * (J - 1)}`);
  const N = (m.t_his as number) + (m.t_pred as number);
  if ((m.n_pre as number) > N) fail(`field "n_pre" must be between 1 and t_his + t_pred (${N}), got ${m.n_pre}`);
  if ((m.switch_frames as number) > (m.t_pred as number)) fail(`field "switch_frames" must be in [1, t_pred = ${m.t_pred}], got ${m.switch_frames}`);
  if ((m.late_t as number) > (m.noise_steps as number)) fail(`field "late_t" must be in [0, noise_steps = ${m.noise_steps}], got ${m.late_t}`);
  if (typeof m.mod_test !== 'number' || !(m.mod_test >= 0 && m.mod_test <= 1)) fail(`field "mod_test" must be a number in [0, 1], got ${show(m.mod_test)}`);
  if (m.cond_per !== undefined && m.cond_per !== 'window' && m.cond_per !== 'sample') fail(`field "cond_per" must be "window" or "sample", got ${show(m.cond_per)}`);
  const sch = m.schedule as Record<string, unknown> | undefined;
  if (!sch || typeof sch !== 'object' || sch.kind !== 'cosine' || typeof sch.s !== 'number' || !(sch.s > 0 && sch.s < 1)) fail('field "schedule" must be {"kind": "cosine", "s": number in (0, 1)}');
  if (m.default_grid !== undefined && !isGrid(m.default_grid)) fail(`field "default_grid" must be one of ${GRIDS.join(', ')}, got ${show(m.default_grid)}`);
  const grid = (m.default_grid ?? 'uniform') as GridKind;
  if (grid === 'uniform') {
    if (gridStepsError(m.default_steps as number, m.noise_steps as number, grid)) fail('field "default_steps" must divide noise_steps and be below it (default_grid uniform)');
  } else if (gridStepsError(m.default_steps as number, m.noise_steps as number, grid)) {
    fail(`field "default_steps" must be in 1..${maxGridSteps(m.noise_steps as number, grid)} for default_grid ${grid}`);
  }
  if (m.default_sampler !== 'ddim' && m.default_sampler !== 'dpmpp') fail(`field "default_sampler" must be "ddim" or "dpmpp", got ${show(m.default_sampler)}`);
  const groups = m.groups;
  if (typeof groups !== 'object' || groups === null || Array.isArray(groups)) fail('field "groups" must be an object');
  for (const [g, idx] of Object.entries(groups as Record<string, unknown>)) {
    if (!Array.isArray(idx) || !idx.length || !idx.every((j) => isInt(j) && j >= 0 && j < J - 1) || new Set(idx).size !== idx.length) {
      fail(`field "groups.${g}" must list distinct root-less joint indices below ${J - 1}`);
    }
  }
  if (m.bone_lengths !== undefined) {
    const b = m.bone_lengths;
    if (!Array.isArray(b) || b.length !== J || !b.every((x) => typeof x === 'number' && Number.isFinite(x))) fail(`field "bone_lengths" must be ${J} numbers`);
    const bad = (b as number[]).findIndex((x, i) => (i === 0 ? x !== 0 : !(x > 0 && x <= MAX_BONE_LENGTH)));
    if (bad >= 0) fail(`field "bone_lengths"[${bad}] = ${show((b as number[])[bad])}: the root's must be 0, every other in (0, ${MAX_BONE_LENGTH}] m`);
  }
  if (m.rigid !== undefined && !isRigidMode(m.rigid)) fail(`field "rigid" must be one of ${RIGID_MODES.join(', ')}, got ${show(m.rigid)}`);
  if (m.x0_clip !== undefined) {
    if (typeof m.x0_clip !== 'number' || !(m.x0_clip >= 1 && m.x0_clip <= 10)) fail(`field "x0_clip" must be a number in [1, 10], got ${show(m.x0_clip)}`);
    if (!m.bone_lengths) fail('field "x0_clip" needs "bone_lengths" (the radius is the bone chain to the root)');
  }
  for (const k of ['dtype', 'variant_of']) if (m[k] !== undefined && (typeof m[k] !== 'string' || (m[k] as string).length > 200)) fail(`field "${k}" must be a string`);
  for (const k of ['training']) if (m[k] !== undefined && (typeof m[k] !== 'object' || m[k] === null || Array.isArray(m[k]))) fail(`field "${k}" must be an object`);
  if (m.metrics !== undefined && !Array.isArray(m.metrics)) fail('field "metrics" must be a list');
  if (m.variants !== undefined) {
    if (!Array.isArray(m.variants)) fail('field "variants" must be a list');
    (m.variants as unknown[]).forEach((v, i) => {
      const o = v as Record<string, unknown>;
      if (typeof v !== 'object' || v === null || ['id', 'onnx', 'sha256', 'dtype'].some((k) => typeof o[k] !== 'string') || !isInt(o.bytes) || (o.bytes as number) < 1) {
        fail(`field "variants"[${i}] must be {id, onnx, sha256, bytes, dtype}`);
      }
    });
  }
  return m as unknown as Manifest;
}
