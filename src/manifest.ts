/**
 * Model manifest (public/models/<id>.json), written by export/onnx_export.py.
 * `parseManifest` validates untrusted JSON and names the first field that is wrong.
 */
import { gridStepsError, isGrid, maxGridSteps } from './grid';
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

/** Validate a parsed JSON value as a manifest; throws ManifestError naming the field. */
export function parseManifest(raw: unknown, source = 'manifest'): Manifest {
  const fail = (msg: string): never => {
    throw new ManifestError(`${source}: ${msg}`);
  };
  if (typeof raw !== 'object' || raw === null || Array.isArray(raw)) fail('not a JSON object');
  const m = raw as Record<string, unknown>;
  if (m.format !== MANIFEST_FORMAT) fail(`unsupported format ${JSON.stringify(m.format)} (this app reads format ${MANIFEST_FORMAT})`);
  for (const k of ['id', 'onnx', 'sha256', 'dataset']) if (typeof m[k] !== 'string' || !(m[k] as string).length) fail(`field "${k}" must be a non-empty string`);
  if (!/^[0-9a-f]{64}$/.test(m.sha256 as string)) fail('field "sha256" must be 64 lowercase hex digits');
  for (const k of ['bytes', 'fps', 't_his', 't_pred', 'n_pre', 'channels', 'noise_steps', 'switch_frames', 'late_t', 'default_steps']) {
    if (!isInt(m[k]) || (m[k] as number) < 0) fail(`field "${k}" must be a non-negative integer`);
  }
  const joints = m.joints, parents = m.parents;
  if (!Array.isArray(joints) || joints.length < 2 || !joints.every((j) => typeof j === 'string')) fail('field "joints" must be a list of at least 2 names');
  const J = (joints as string[]).length;
  if (!Array.isArray(parents) || parents.length !== J) fail(`field "parents" must have one entry per joint (${J})`);
  (parents as unknown[]).forEach((p, i) => {
    if (!isInt(p) || (i === 0 ? p !== -1 : p < 0 || p >= i)) fail(`field "parents"[${i}] = ${JSON.stringify(p)} is not a valid parent`);
  });
  if ((m.channels as number) !== 3 * (J - 1)) fail(`field "channels" (${m.channels}) must be 3 x (joints - 1) = ${3 * (J - 1)}`);
  if ((m.n_pre as number) < 1 || (m.n_pre as number) > (m.t_his as number) + (m.t_pred as number)) fail('field "n_pre" must be between 1 and t_his + t_pred');
  if (typeof m.mod_test !== 'number' || m.mod_test < 0 || m.mod_test > 1) fail('field "mod_test" must be a number in [0, 1]');
  const sch = m.schedule as Record<string, unknown> | undefined;
  if (!sch || sch.kind !== 'cosine' || typeof sch.s !== 'number') fail('field "schedule" must be {"kind": "cosine", "s": number}');
  if (m.default_grid !== undefined && !isGrid(m.default_grid)) fail(`field "default_grid" must be one of ${GRIDS.join(', ')}, got ${JSON.stringify(m.default_grid)}`);
  const grid = (m.default_grid ?? 'uniform') as GridKind;
  if (!isInt(m.noise_steps) || (m.noise_steps as number) < 2) fail('field "noise_steps" must be an integer >= 2');
  if (grid === 'uniform') {
    if (gridStepsError(m.default_steps as number, m.noise_steps as number, grid)) fail('field "default_steps" must divide noise_steps and be below it (default_grid uniform)');
  } else if (gridStepsError(m.default_steps as number, m.noise_steps as number, grid)) {
    fail(`field "default_steps" must be in 1..${maxGridSteps(m.noise_steps as number, grid)} for default_grid ${grid}`);
  }
  if (m.default_sampler !== 'ddim' && m.default_sampler !== 'dpmpp') fail('field "default_sampler" must be "ddim" or "dpmpp"');
  const groups = m.groups;
  if (typeof groups !== 'object' || groups === null || Array.isArray(groups)) fail('field "groups" must be an object');
  for (const [g, idx] of Object.entries(groups as Record<string, unknown>)) {
    if (!Array.isArray(idx) || !idx.every((j) => isInt(j) && j >= 0 && j < J - 1)) fail(`field "groups.${g}" must list root-less joint indices below ${J - 1}`);
  }
  if (m.bone_lengths !== undefined && (!Array.isArray(m.bone_lengths) || m.bone_lengths.length !== J || !m.bone_lengths.every((x) => typeof x === 'number' && isFinite(x)))) {
    fail(`field "bone_lengths" must be ${J} numbers`);
  }
  if (m.x0_clip !== undefined) {
    if (typeof m.x0_clip !== 'number' || !(m.x0_clip >= 1 && m.x0_clip <= 10)) fail(`field "x0_clip" must be a number in [1, 10], got ${JSON.stringify(m.x0_clip)}`);
    if (!m.bone_lengths) fail('field "x0_clip" needs "bone_lengths" (the radius is the bone chain to the root)');
    if (!(m.bone_lengths as number[]).slice(1).every((x) => x > 0)) fail('field "x0_clip" needs positive "bone_lengths" for every joint but the root');
  }
  return m as unknown as Manifest;
}
