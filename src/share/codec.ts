/**
 * Share links: a prediction (model, settings, observation, inputs and the K
 * sample spectra) as a compact URL fragment payload, `#s=<base64url>`.
 *
 * Byte layout, format 1 (all multi-byte integers little-endian):
 *
 *   off  size  field
 *   0    1     format version (1)                    } the envelope: the same in
 *   1    3     total length in bytes, u24            } every version, so a newer
 *   4    1     CRC-8 (poly 0x07) of bytes 0..3       } link is recognised
 *   5    4     CRC-32 of bytes 0..4 and 9..end       }
 *   9    1     model id length n (1..64)
 *   10   n     model id, ASCII [A-Za-z0-9][A-Za-z0-9._-]*
 *   10+n 32    model sha256
 *   ...        varints and bytes: mode u8, sampler u8 (low nibble: sampler;
 *              high nibble: time grid, its code in SHARE_GRID_CODES (0 = uniform, 1 quadratic, 2 linear, 3 signal), which
 *              every link made before grids existed has), steps, seed u32, K,
 *              t_his, joints, n_pre, t_pred (checked against the manifest),
 *              flags u8 (1 switchFrames, 2 target, 4 parts, 8 reference, 16 rigid end:
 *              the samples' bones are held at the observation's lengths after the DCT, rigid.ts;
 *              32 held exactly: control's held parts are the reference from frame t_his on,
 *              predict.ts holdParts; a link without it holds them within the DCT's span),
 *              [switchFrames], [target frames M], [parts bitmask in the
 *              manifest's group order], spectrum step code (q = code x 0.1 um),
 *              u8 predictor orders - 1 (bits 0-1 observation, 2-3 target, 4-5 reference)
 *   ...        range-coded integers to the end: observation (0.1 mm steps,
 *              world [H][J][3]), [target (0.1 mm, [M][C])], [reference
 *              (0.1 mm, [N][C])], spectra (steps of q, [K][L][C]); see streams.ts
 *
 * Decoding checks, in order: size of the text, alphabet, header CRC-8,
 * version, length (truncated?), CRC-32, model, every count against the manifest
 * and hard limits, then decodes into arrays whose sizes are known and capped
 * before any is allocated. Only numbers and the manifest's own strings come out.
 */
import { dctInverse, makeDct, type Dct } from '../dct';
import { toModelSpace } from '../pose';
import { observedLengths, projectRigidRows } from '../rigid';
import { type ModelDims, modelDims } from '../dims';
import { gridStepsError, maxGridSteps } from '../grid';
import type { Manifest } from '../manifest';
import type { Mode } from '../completion';
import type { SamplerKind } from '../sampler';
import type { SamplingConfig, SamplingRequest } from '../sampling';
import type { GridKind } from '../schedule';

/**
 * The time grid's wire code (the high nibble of the sampler byte), frozen: links already
 * out there use these numbers, so a new grid is appended, never inserted.
 */
export const SHARE_GRID_CODES: readonly GridKind[] = Object.freeze(['uniform', 'quadratic', 'linear', 'signal'] as GridKind[]);
import { ByteReader, ByteWriter, crc32, crc8, fromBase64Url, toBase64Url } from './bytes';
import { ShareError } from './error';
import { chooseStep, Q_CODE_MAX, Q_PER_METRE } from './quant';
import { RangeDecoder, RangeEncoder } from './range';
import { decoderSym, encoderSym, MAX_ORDER, walkMotion, walkSpectra, type MotionSpec, type Sym } from './streams';

export { ShareError, type ShareErrorCode } from './error';

/** The modes and samplers a link names: the core's (their wire codes are frozen below, in MODES and SAMPLERS). */
export type ShareMode = Mode;
export type ShareSampler = SamplerKind;

/** A view in a link: its sampling config (grid absent = 'uniform'; parts in control mode only) and its arrays. */
export interface SharedView extends Omit<SamplingRequest, 'sampler'>, Pick<SamplingConfig, 'sampler'> {
  modelId: string;
  modelSha256: string;
  /** World positions [H][J][3], metres, z up, root included. */
  observation: Float32Array;
  switchFrames?: number;
  /** Switch: [M][C] model space. */
  target?: Float64Array;
  /** Control: [N][C] model space. */
  reference?: Float64Array;
  /** [K][L][C] final DCT spectra. */
  spectra: Float64Array;
  /** The samples are the spectra's motions made rigid at the end (rigid.ts, modes 'end' and 'both'). */
  rigidEnd?: boolean;
  /** Control: the held parts are the reference itself from frame t_his on (predict.ts holdParts), not the spectra's. */
  heldExact?: boolean;
}

/** How the decoder finds the manifest a link names. */
export type ManifestSource =
  | Manifest
  | readonly Manifest[]
  | ReadonlyMap<string, Manifest>
  | ((id: string, sha256: string) => Manifest | null | undefined);

/** The current (and only) format this code writes and reads. */
export const SHARE_FORMAT = 1;

export const SHARE_LIMITS = {
  /** Longest payload text accepted (and written). */
  payloadChars: 65536,
  /** Most bytes of arrays a link may decode to. */
  decodedBytes: 2 * 1024 * 1024,
  /** Most samples in a link. */
  samples: 50,
  /** Longest model id (ASCII characters). */
  idBytes: 64,
  /** Most body parts a manifest may have for its parts bitmask. */
  groups: 30,
  /** Largest coordinate magnitude, metres. */
  metres: 1000,
} as const;

/** Observation, target and reference: integers at this many steps per metre (0.1 mm). */
export const POSITION_STEPS_PER_METRE = 10000;
/** The encoder keeps every reconstructed joint of every sample within this (metres). */
export const SPECTRUM_ERROR_TARGET = 0.9e-3;
/** How much finer the spectra of samples made rigid at the end may be stored, tried in order (see encodeShare). */
const RIGID_FINER = [1.5, 2, 3, 4, 6, 8, 12, 16, 24];

const ENVELOPE = 9;
const SHA_BYTES = 32;
const MODES: readonly ShareMode[] = ['predict', 'switch', 'control'];
const SAMPLERS: readonly ShareSampler[] = ['ddim', 'dpmpp'];
const F_SWITCH = 1, F_TARGET = 2, F_PARTS = 4, F_REFERENCE = 8, F_RIGID_END = 16, F_HELD_EXACT = 32;
const MAX_BYTES = Math.floor((SHARE_LIMITS.payloadChars * 3) / 4);
/** Model ids a link can name: plain ASCII, so that no markup or control character ever comes out of a link. */
const MODEL_ID = /^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$/;

interface Dims extends ModelDims {
  tPred: number;
  groups: string[];
}

/** The shapes a manifest gives, or null when they are unusable (parseManifest rules these out; a hand-made object may not). */
function dimsOrNull(m: Manifest): Dims | null {
  const ok = (v: unknown, lo: number): v is number => Number.isInteger(v) && (v as number) >= lo;
  if (!m || typeof m !== 'object' || !Array.isArray(m.joints) || !Array.isArray(m.parents) || !m.groups || typeof m.groups !== 'object') return null;
  const J = m.joints.length;
  if (J < 2 || m.parents.length !== J || m.parents[0] !== -1) return null;
  for (let j = 1; j < J; j++) if (!(ok(m.parents[j], 0) && m.parents[j] < j)) return null; // parents come first: the codec predicts a joint from its parent
  if (!ok(m.t_his, 1) || !ok(m.t_pred, 1) || !ok(m.n_pre, 1) || !ok(m.noise_steps, 2) || m.channels !== 3 * (J - 1)) return null;
  const d = modelDims(m);
  if (d.L > d.N) return null;
  return { ...d, tPred: d.F, groups: Object.keys(m.groups) };
}

function dims(m: Manifest, code: 'invalid' | 'model'): Dims {
  const d = dimsOrNull(m);
  if (!d) throw new ShareError(code, `the manifest of model ${String(m?.id)} is unusable for share links (bad joints, parents or sizes)`);
  return d;
}

const dctCache = new Map<string, Dct>();
function dctFor(N: number, L: number): Dct {
  const key = `${N}x${L}`;
  let d = dctCache.get(key);
  if (!d) {
    d = makeDct(N, L);
    if (dctCache.size > 8) dctCache.clear();
    dctCache.set(key, d);
  }
  return d;
}

/** Spatial parents of the channels of a world pose [J][3] (joint j, axis d: 3j + d). */
function worldParents(parents: readonly number[]): Int32Array {
  const J = parents.length;
  const p = new Int32Array(3 * J);
  for (let j = 0; j < J; j++) for (let d = 0; d < 3; d++) p[3 * j + d] = parents[j] >= 0 ? 3 * parents[j] + d : -1;
  return p;
}

/** Spatial parents of model-space channels (root dropped: joint j, axis d at 3(j-1) + d). */
function modelParents(parents: readonly number[]): Int32Array {
  const J = parents.length;
  const p = new Int32Array(3 * (J - 1));
  for (let j = 1; j < J; j++) for (let d = 0; d < 3; d++) p[3 * (j - 1) + d] = parents[j] >= 1 ? 3 * (parents[j] - 1) + d : -1;
  return p;
}

/** Model-space integers of the first `frames` frames of world-position integers (root-relative, root dropped). */
function modelInts(world: Float64Array, frames: number, J: number): Float64Array {
  const C = 3 * (J - 1);
  const out = new Float64Array(frames * C);
  for (let f = 0; f < frames; f++) {
    for (let j = 1; j < J; j++) for (let d = 0; d < 3; d++) out[f * C + 3 * (j - 1) + d] = world[(f * J + j) * 3 + d] - world[f * J * 3 + d];
  }
  return out;
}

const hex = (b: Uint8Array): string => Array.from(b, (x) => x.toString(16).padStart(2, '0')).join('');

/** Bytes of arrays a link decodes to: the integers (float64) and the outputs, the observation's model-space copy included. */
function decodedSize(d: Dims, K: number, M: number, hasRef: boolean): number {
  const { H, N, L, C, J } = d;
  const rest = M * C + (hasRef ? N * C : 0) + K * L * C;
  return 8 * (H * J * 3 + rest + H * C) + 4 * H * J * 3 + 8 * rest;
}

// ------------------------------------------------------------------ encoding

function invalid(msg: string): never {
  throw new ShareError('invalid', `cannot share this view: ${msg}`);
}

function checkArray(a: unknown, kind: 'f32' | 'f64', length: number, name: string, limit: number): asserts a is Float32Array | Float64Array {
  const ok = kind === 'f32' ? a instanceof Float32Array : a instanceof Float64Array;
  if (!ok) invalid(`${name} must be a ${kind === 'f32' ? 'Float32Array' : 'Float64Array'}`);
  const arr = a as Float32Array | Float64Array;
  if (arr.length !== length) invalid(`${name} must have ${length} values, has ${arr.length}`);
  for (let i = 0; i < arr.length; i++) {
    if (!(Math.abs(arr[i]) <= limit)) invalid(`${name}[${i}] = ${arr[i]} is not a finite number of at most ${limit} in magnitude`);
  }
}

function quantisePositions(a: ArrayLike<number>): Float64Array {
  const out = new Float64Array(a.length);
  for (let i = 0; i < a.length; i++) out[i] = Math.round(a[i] * POSITION_STEPS_PER_METRE);
  return out;
}

/** Encodes a view as a URL fragment payload (base64url, no padding). Throws ShareError('invalid' | 'too-large'). */
export function encodeShare(view: SharedView, manifest: Manifest): string {
  const d = dims(manifest, 'invalid');
  const { H, N, L, C, J } = d;
  if (view.modelId !== manifest.id) invalid(`the view is for model "${view.modelId}", not "${manifest.id}"`);
  if (view.modelSha256 !== manifest.sha256) invalid(`the view's model sha256 does not match manifest "${manifest.id}"`);
  if (typeof manifest.id !== 'string' || !MODEL_ID.test(manifest.id)) invalid(`model id ${JSON.stringify(manifest.id)} cannot go in a link (1..${SHARE_LIMITS.idBytes} of A-Z a-z 0-9 . _ -)`);
  const idBytes = Uint8Array.from(manifest.id, (ch) => ch.charCodeAt(0));
  if (!/^[0-9a-f]{64}$/.test(manifest.sha256)) invalid('model sha256 must be 64 lowercase hex digits');
  const mode = MODES.indexOf(view.mode);
  if (mode < 0) invalid(`mode must be one of ${MODES.join(', ')}`);
  const sampler = SAMPLERS.indexOf(view.sampler);
  if (sampler < 0) invalid(`sampler must be one of ${SAMPLERS.join(', ')}`);
  const grid = SHARE_GRID_CODES.indexOf(view.grid ?? 'uniform');
  if (grid < 0) invalid(`grid must be one of ${SHARE_GRID_CODES.join(', ')}`);
  const T = manifest.noise_steps;
  if (gridStepsError(view.steps, T, SHARE_GRID_CODES[grid])) {
    invalid(SHARE_GRID_CODES[grid] === 'uniform' ? `steps must divide ${T} and be below it, got ${view.steps}` : `steps must be 1..${maxGridSteps(T, SHARE_GRID_CODES[grid])} on the ${SHARE_GRID_CODES[grid]} grid, got ${view.steps}`);
  }
  if (!Number.isInteger(view.seed) || view.seed < 0 || view.seed > 0xffffffff) invalid(`seed must be an unsigned 32-bit integer, got ${view.seed}`);
  const K = view.samples;
  if (!Number.isInteger(K) || K < 1 || K > SHARE_LIMITS.samples) invalid(`samples must be 1..${SHARE_LIMITS.samples}, got ${K}`);
  checkArray(view.observation, 'f32', H * J * 3, 'observation', SHARE_LIMITS.metres);
  const specLimit = SHARE_LIMITS.metres * Math.sqrt(N);
  checkArray(view.spectra, 'f64', K * L * C, 'spectra', specLimit);

  let flags = 0;
  let M = 0;
  if (view.switchFrames !== undefined) {
    if (!Number.isInteger(view.switchFrames) || view.switchFrames < 1 || view.switchFrames > d.tPred) invalid(`switchFrames must be 1..${d.tPred}, got ${view.switchFrames}`);
    flags |= F_SWITCH;
  }
  if (view.target !== undefined) {
    const t = view.target;
    if (!(t instanceof Float64Array) || t.length === 0 || t.length % C !== 0 || t.length / C > N - H) invalid(`target must be a Float64Array of 1..${N - H} frames of ${C} values`);
    M = t.length / C;
    checkArray(t, 'f64', M * C, 'target', SHARE_LIMITS.metres);
    flags |= F_TARGET;
  }
  let partsMask = 0;
  if (view.parts !== undefined) {
    if (!Array.isArray(view.parts)) invalid('parts must be a list of body-part names');
    if (d.groups.length > SHARE_LIMITS.groups) invalid(`the model has ${d.groups.length} body parts; links carry at most ${SHARE_LIMITS.groups}`);
    for (const p of view.parts) {
      const g = d.groups.indexOf(p);
      if (g < 0) invalid(`unknown body part ${JSON.stringify(p)}; known: ${d.groups.join(', ')}`);
      partsMask |= 1 << g;
    }
    flags |= F_PARTS;
  }
  if (view.reference !== undefined) {
    checkArray(view.reference, 'f64', N * C, 'reference', SHARE_LIMITS.metres);
    flags |= F_REFERENCE;
  }
  if (view.rigidEnd) flags |= F_RIGID_END;
  if (view.heldExact) {
    if (view.mode !== 'control') invalid('heldExact is for control samples');
    flags |= F_HELD_EXACT;
  }
  if (view.mode === 'switch' && (!(flags & F_TARGET) || !(flags & F_SWITCH))) invalid('switch needs target and switchFrames');
  if (view.mode === 'control' && (!(flags & F_REFERENCE) || !partsMask)) invalid('control needs a reference and at least one body part');
  const size = decodedSize(d, K, M, !!(flags & F_REFERENCE));
  if (size > SHARE_LIMITS.decodedBytes) throw new ShareError('too-large', `this view is too large to share as a link (${size} bytes of arrays; the most is ${SHARE_LIMITS.decodedBytes}): share fewer samples`);

  // positions
  const obsInts = quantisePositions(view.observation);
  const obsDecoded = Float32Array.from(obsInts, (v) => v / POSITION_STEPS_PER_METRE);
  const last = (H - 1) * J * 3;
  const rootDelta = [0, 1, 2].map((i) => obsDecoded[last + i] - view.observation[last + i]);
  const targetInts = flags & F_TARGET ? quantisePositions(view.target!) : null;
  const refInts = flags & F_REFERENCE ? quantisePositions(view.reference!) : null;
  const dct = dctFor(N, L);
  let step = chooseStep(dct, view.spectra, K, C, rootDelta, SPECTRUM_ERROR_TARGET);
  // rigid end: the decoder places each joint from its parent along the decoded bone, so errors add up
  // along a chain; the step is made finer until the rigid samples it decodes to are within the target too
  if (view.rigidEnd) {
    const par = manifest.parents;
    const exact = dctInverse(dct, view.spectra, C, K);
    projectRigidRows(exact, K, K, N, par, [observedLengths(toModelSpace(view.observation, H, J), H, par)]);
    const lengthsQ = [observedLengths(toModelSpace(obsDecoded, H, J), H, par)];
    for (const finer of RIGID_FINER) {
      step = chooseStep(dct, view.spectra, K, C, rootDelta, SPECTRUM_ERROR_TARGET / finer);
      const qq = step.code / Q_PER_METRE;
      const back = dctInverse(dct, step.ints.map((v) => v * qq), C, K);
      projectRigidRows(back, K, K, N, par, lengthsQ);
      let worst = 0;
      for (let i = 0; i < back.length; i += 3) worst = Math.max(worst, Math.hypot(back[i] - exact[i], back[i + 1] - exact[i + 1], back[i + 2] - exact[i + 2]));
      if (worst + Math.hypot(rootDelta[0], rootDelta[1], rootDelta[2]) <= SPECTRUM_ERROR_TARGET) break;
    }
  }
  if (!(step.maxError <= SPECTRUM_ERROR_TARGET)) invalid('the samples cannot be stored within the error target');

  const w = new ByteWriter();
  w.u8(SHARE_FORMAT);
  for (let i = 0; i < 8; i++) w.u8(0); // length, CRC-8, CRC-32: filled in below
  w.u8(idBytes.length);
  w.bytes(idBytes);
  for (let i = 0; i < SHA_BYTES; i++) w.u8(parseInt(manifest.sha256.slice(2 * i, 2 * i + 2), 16));
  w.u8(mode);
  w.u8(sampler | (grid << 4));
  w.uvar(view.steps);
  for (let i = 0; i < 4; i++) w.u8(Math.floor(view.seed / 2 ** (8 * i)) & 255);
  w.uvar(K);
  w.uvar(H);
  w.uvar(J);
  w.uvar(L);
  w.uvar(d.tPred);
  w.u8(flags);
  if (flags & F_SWITCH) w.uvar(view.switchFrames!);
  if (flags & F_TARGET) w.uvar(M);
  if (flags & F_PARTS) w.uvar(partsMask);
  w.uvar(step.code);
  const orders: Orders = [2, 2, 2];
  motionSpecs(manifest, d, M, obsInts, !!targetInts, !!refInts, orders).forEach((s, i) => {
    if (s) orders[i] = bestOrder(s, [obsInts, targetInts, refInts][i]!);
  });
  w.u8((orders[0] - 1) | ((orders[1] - 1) << 2) | ((orders[2] - 1) << 4));
  const enc = new RangeEncoder();
  walkSections(encoderSym(enc), manifest, d, K, M, orders, obsInts, targetInts, refInts, step.ints);
  w.bytes(enc.finish());
  const bytes = w.finish();
  if (bytes.length > MAX_BYTES) {
    throw new ShareError('too-large', `this view is too large to share as a link (${Math.ceil((bytes.length * 4) / 3)} characters; the most is ${SHARE_LIMITS.payloadChars}): share fewer samples`);
  }
  sealEnvelope(bytes);
  const text = toBase64Url(bytes);
  // self-check: the link decodes to exactly the numbers meant
  const back = decodeOpened(open(text), manifest);
  const q = step.code / Q_PER_METRE;
  const same = (a: ArrayLike<number> | undefined, ints: ArrayLike<number> | null, f: (v: number) => number): boolean => {
    if (!ints) return a === undefined;
    if (!a || a.length !== ints.length) return false;
    for (let i = 0; i < a.length; i++) if (a[i] !== f(ints[i])) return false;
    return true;
  };
  const pos = (v: number) => v / POSITION_STEPS_PER_METRE;
  if (!same(back.observation, obsDecoded, (v) => v) || !same(back.spectra, step.ints, (v) => v * q) || !same(back.target, targetInts, pos) || !same(back.reference, refInts, pos)) {
    throw new Error('share link self-check failed: the link does not decode to what was encoded (a bug in src/share)');
  }
  return text;
}

/** Writes length, CRC-8 and CRC-32 into bytes 1..8 of a finished payload. */
export function sealEnvelope(bytes: Uint8Array): void {
  const n = bytes.length;
  bytes[1] = n & 255;
  bytes[2] = (n >> 8) & 255;
  bytes[3] = (n >> 16) & 255;
  bytes[4] = crc8(bytes, 0, 4);
  const c = crc32(bytes, ENVELOPE, n, crc32(bytes, 0, 5));
  for (let i = 0; i < 4; i++) bytes[5 + i] = (c >>> (8 * i)) & 255;
}

type Orders = [number, number, number];

/** The motion sections: observation, target, reference (when present). The reference's first H frames are predicted from the observation. */
function motionSpecs(m: Manifest, d: Dims, M: number, obs: Float64Array, hasTarget: boolean, hasRef: boolean, orders: Orders): (MotionSpec | null)[] {
  const { H, N, C, J } = d;
  const limit = SHARE_LIMITS.metres * POSITION_STEPS_PER_METRE;
  const mp = modelParents(m.parents);
  return [
    { frames: H, channels: 3 * J, parent: worldParents(m.parents), order: orders[0], limit, what: 'observation' },
    hasTarget ? { frames: M, channels: C, parent: mp, order: orders[1], limit, what: 'target pose' } : null,
    hasRef ? { frames: N, channels: C, parent: mp, order: orders[2], external: { frames: H, values: modelInts(obs, H, J) }, limit, what: 'reference motion' } : null,
  ];
}

function walkSections(sym: Sym, m: Manifest, d: Dims, K: number, M: number, orders: Orders, obs: Float64Array, target: Float64Array | null, ref: Float64Array | null, spectra: Float64Array): void {
  const { N, L, C } = d;
  walkMotion(sym, motionSpecs(m, d, M, obs, false, false, orders)[0]!, obs);
  // (the reference is predicted from the observation: build its spec once the observation is known)
  const specs = motionSpecs(m, d, M, obs, !!target, !!ref, orders);
  if (target) walkMotion(sym, specs[1]!, target);
  if (ref) walkMotion(sym, specs[2]!, ref);
  walkSpectra(sym, K, L, C, Math.ceil(SHARE_LIMITS.metres * Math.sqrt(N) * Q_PER_METRE) + 1000, spectra);
}

/** The predictor order (1..MAX_ORDER) that codes a motion section smallest. */
function bestOrder(spec: MotionSpec, x: Float64Array): number {
  let best = 1, size = Infinity;
  for (let o = 1; o <= MAX_ORDER; o++) {
    const enc = new RangeEncoder();
    walkMotion(encoderSym(enc), { ...spec, order: o }, x.slice());
    const n = enc.finish().length;
    if (n < size) {
      size = n;
      best = o;
    }
  }
  return best;
}

// ------------------------------------------------------------------ decoding

export interface ShareHeader {
  version: number;
  modelId: string;
  modelSha256: string;
  /** Payload size in bytes. */
  bytes: number;
}

interface Opened extends ShareHeader {
  buf: Uint8Array;
  /** Offset of the first byte after the model sha256. */
  body: number;
}

const corrupt = (why: string): never => {
  throw new ShareError('corrupt', `this link is damaged (${why}); ask for the link again`);
};

function open(payload: string): Opened {
  if (typeof payload !== 'string') throw new ShareError('format', 'this is not a share link (not text)');
  if (payload.length === 0) throw new ShareError('empty', 'the link holds no shared prediction (nothing after "#s=")');
  if (payload.length > SHARE_LIMITS.payloadChars) {
    throw new ShareError('too-large', `this link is too long (${payload.length} characters; the most this app reads is ${SHARE_LIMITS.payloadChars})`);
  }
  const { bytes: buf, canonical } = fromBase64Url(payload);
  const truncated = (): never => {
    throw new ShareError('truncated', 'this link is incomplete (it ends early); was it cut off when copied?');
  };
  if (buf.length < 5) truncated();
  if (crc8(buf, 0, 4) !== buf[4]) corrupt('header checksum mismatch');
  const version = buf[0];
  if (version === 0) throw new ShareError('format', 'this is not a share link (format 0)');
  if (version !== SHARE_FORMAT) {
    throw new ShareError('version', version > SHARE_FORMAT
      ? `this link was made by a newer version of the app (format ${version}; this app reads ${SHARE_FORMAT}); reload the page or update the app`
      : `this link uses format ${version}, which this app no longer reads (it reads ${SHARE_FORMAT})`);
  }
  const n = buf[1] | (buf[2] << 8) | (buf[3] << 16);
  if (n > MAX_BYTES) corrupt(`it claims ${n} bytes, more than a link can hold`);
  if (n < ENVELOPE + 1 + 1 + SHA_BYTES) corrupt(`it claims ${n} bytes, fewer than any link has`);
  if (buf.length < n) truncated();
  if (buf.length > n) corrupt('it has extra characters at the end');
  const stored = (buf[5] | (buf[6] << 8) | (buf[7] << 16) | (buf[8] << 24)) >>> 0;
  if (crc32(buf, ENVELOPE, n, crc32(buf, 0, 5)) !== stored) corrupt('checksum mismatch');
  if (!canonical) corrupt('its last character was altered');
  const r = new ByteReader(buf, ENVELOPE, n);
  const idLen = r.u8();
  if (idLen < 1 || idLen > SHARE_LIMITS.idBytes) corrupt('bad model id length');
  const modelId = String.fromCharCode(...r.bytes(idLen));
  if (!MODEL_ID.test(modelId)) throw new ShareError('invalid', 'this link names an impossible model id');
  const modelSha256 = hex(r.bytes(SHA_BYTES));
  return { version, modelId, modelSha256, bytes: n, buf, body: r.pos };
}

/**
 * Checks a payload's envelope and reads which model it needs, without a
 * manifest (to pick or fetch the model first). Throws ShareError.
 */
export function readShareHeader(payload: string): ShareHeader {
  const o = guard(() => open(payload));
  return { version: o.version, modelId: o.modelId, modelSha256: o.modelSha256, bytes: o.bytes };
}

function findManifest(src: ManifestSource, id: string, sha: string): Manifest | undefined {
  let m: Manifest | null | undefined;
  if (typeof src === 'function') m = src(id, sha);
  else if (Array.isArray(src)) m = (src as readonly Manifest[]).find((x) => x.id === id);
  else if (typeof (src as ReadonlyMap<string, Manifest>).get === 'function' && typeof (src as ReadonlyMap<string, Manifest>).has === 'function') m = (src as ReadonlyMap<string, Manifest>).get(id);
  else m = src as Manifest;
  return m && typeof m === 'object' && m.id === id ? m : undefined;
}

function guard<T>(f: () => T): T {
  try {
    return f();
  } catch (e) {
    if (e instanceof ShareError) throw e;
    throw new ShareError('corrupt', `this link could not be read (internal error: ${e instanceof Error ? e.message : String(e)})`);
  }
}

/** Decodes a payload into a view for one of the given models. Throws ShareError, and nothing else. */
export function decodeShare(payload: string, manifests: ManifestSource): SharedView {
  return guard(() => decodeOpened(open(payload), manifests));
}

function decodeOpened(o: Opened, manifests: ManifestSource): SharedView {
  const m = findManifest(manifests, o.modelId, o.modelSha256);
  if (!m) throw new ShareError('model', `this link is for model ${o.modelId}, which this app does not have`);
  if (m.sha256 !== o.modelSha256) {
    throw new ShareError('model', `this link was made with a different build of model ${o.modelId} (sha256 ${o.modelSha256.slice(0, 12)}...; this app has ${m.sha256.slice(0, 12)}...)`);
  }
  const d = dims(m, 'model');
  const { H, N, L, C, J } = d;
  const bad = (what: string): never => {
    throw new ShareError('invalid', `this link holds an impossible setting (${what})`);
  };
  const r = new ByteReader(o.buf, o.body, o.bytes);
  const mode = MODES[r.u8()] ?? bad('unknown mode');
  const sg = r.u8();
  const sampler = SAMPLERS[sg & 15] ?? bad('unknown sampler');
  const grid = SHARE_GRID_CODES[sg >> 4] ?? bad(`unknown time grid #${sg >> 4}; this app knows ${SHARE_GRID_CODES.join(', ')} (a newer version of the app may know it)`);
  const steps = r.uvar();
  const T = m.noise_steps;
  if (gridStepsError(steps, T, grid)) {
    bad(grid === 'uniform' ? `${steps} steps; steps must divide ${T} and be below it` : `${steps} steps on the ${grid} grid, which takes 1..${maxGridSteps(T, grid)}`);
  }
  const sb = r.bytes(4);
  const seed = (sb[0] | (sb[1] << 8) | (sb[2] << 16) | (sb[3] << 24)) >>> 0;
  const K = r.uvar();
  if (K < 1 || K > SHARE_LIMITS.samples) bad(`${K} samples; the most is ${SHARE_LIMITS.samples}`);
  const shape = [r.uvar(), r.uvar(), r.uvar(), r.uvar()];
  if (shape[0] !== H || shape[1] !== J || shape[2] !== L || shape[3] !== d.tPred) {
    throw new ShareError('model', `this link's shapes (${shape.join(', ')}) do not match model ${m.id} (${H}, ${J}, ${L}, ${d.tPred})`);
  }
  const flags = r.u8();
  if (flags & ~(F_SWITCH | F_TARGET | F_PARTS | F_REFERENCE | F_RIGID_END | F_HELD_EXACT)) bad('unknown flags');
  if (flags & F_HELD_EXACT && mode !== 'control') bad('parts held exactly outside control');
  let switchFrames: number | undefined;
  if (flags & F_SWITCH) {
    switchFrames = r.uvar();
    if (switchFrames < 1 || switchFrames > d.tPred) bad(`switch over ${switchFrames} frames; the most is ${d.tPred}`);
  }
  let M = 0;
  if (flags & F_TARGET) {
    M = r.uvar();
    if (M < 1 || M > N - H) bad(`a target of ${M} frames; the most is ${N - H}`);
  }
  let parts: string[] | undefined;
  if (flags & F_PARTS) {
    const mask = r.uvar();
    const G = Math.min(d.groups.length, SHARE_LIMITS.groups);
    if (mask >= 2 ** G) bad('a body part this model does not have');
    parts = d.groups.filter((_, g) => Math.floor(mask / 2 ** g) % 2 === 1);
  }
  if (mode === 'switch' && (!(flags & F_TARGET) || !(flags & F_SWITCH))) bad('switch without a target');
  if (mode === 'control' && (!(flags & F_REFERENCE) || !parts?.length)) bad('control without a reference or body parts');
  const qCode = r.uvar();
  if (qCode < 1 || qCode > Q_CODE_MAX) bad('spectrum step out of range');
  const ob = r.u8();
  if (ob >= 64) bad('unknown predictor');
  const orders: Orders = [(ob & 3) + 1, ((ob >> 2) & 3) + 1, ((ob >> 4) & 3) + 1];
  const size = decodedSize(d, K, M, !!(flags & F_REFERENCE));
  if (!(size <= SHARE_LIMITS.decodedBytes)) {
    throw new ShareError('too-large', `this link would decode to ${size} bytes of arrays; the most this app accepts is ${SHARE_LIMITS.decodedBytes}`);
  }

  const obs = new Float64Array(H * J * 3);
  const target = flags & F_TARGET ? new Float64Array(M * C) : null;
  const ref = flags & F_REFERENCE ? new Float64Array(N * C) : null;
  const spec = new Float64Array(K * L * C);
  const dec = new RangeDecoder(o.buf, r.pos, o.bytes);
  walkSections(decoderSym(dec), m, d, K, M, orders, obs, target, ref, spec);
  if (dec.overrun > 0) corrupt('its numbers end early');
  if (dec.unread > 0) corrupt('it has data after its numbers');

  const q = qCode / Q_PER_METRE;
  const specLimit = SHARE_LIMITS.metres * Math.sqrt(N);
  const spectra = spec.map((v) => v * q);
  for (let i = 0; i < spectra.length; i++) if (!(Math.abs(spectra[i]) <= specLimit)) bad('a sample far outside any plausible motion');
  const view: SharedView = {
    modelId: m.id,
    modelSha256: m.sha256,
    mode,
    sampler,
    ...(grid !== 'uniform' ? { grid } : {}),
    steps,
    seed,
    samples: K,
    observation: Float32Array.from(obs, (v) => v / POSITION_STEPS_PER_METRE),
    spectra,
  };
  if (switchFrames !== undefined) view.switchFrames = switchFrames;
  if (target) view.target = target.map((v) => v / POSITION_STEPS_PER_METRE);
  if (parts) view.parts = parts;
  if (ref) view.reference = ref.map((v) => v / POSITION_STEPS_PER_METRE);
  if (flags & F_RIGID_END) view.rigidEnd = true;
  if (flags & F_HELD_EXACT) view.heldExact = true;
  return view;
}

// ------------------------------------------------------------------ URLs

/** `base` with its fragment replaced by `#s=<payload>`. */
export function shareUrl(base: string, payload: string): string {
  const h = base.indexOf('#');
  return `${h >= 0 ? base.slice(0, h) : base}#s=${payload}`;
}

/** The payload of a share URL (or of a bare `#s=...` fragment), or null when it has none. ASCII whitespace inside it is dropped. */
export function payloadFromUrl(href: string): string | null {
  if (typeof href !== 'string') return null;
  const h = href.indexOf('#');
  if (h < 0) return null;
  for (const part of href.slice(h + 1).split('&')) {
    if (part.startsWith('s=')) return part.slice(2).replace(/[\t\n\f\r ]+/g, '');
  }
  return null;
}

/** Largest 3D distance (metres) between the world positions two views' samples reconstruct to, over every sample, frame and joint. */
export function sampleWorldError(a: SharedView, b: SharedView, manifest: Manifest): number {
  const { H, N, L, C, J } = dims(manifest, 'invalid');
  const dct = dctFor(N, L);
  const K = Math.min(a.samples, b.samples);
  const xa = dctInverse(dct, a.spectra, C, K), xb = dctInverse(dct, b.spectra, C, K);
  const last = (H - 1) * J * 3;
  const ra = a.observation.subarray(last, last + 3), rb = b.observation.subarray(last, last + 3);
  let worst = Math.hypot(ra[0] - rb[0], ra[1] - rb[1], ra[2] - rb[2]);
  for (let f = 0; f < K * N; f++) {
    for (let j = 0; j < J - 1; j++) {
      const o = f * C + 3 * j;
      worst = Math.max(worst, Math.hypot(ra[0] + xa[o] - rb[0] - xb[o], ra[1] + xa[o + 1] - rb[1] - xb[o + 1], ra[2] + xa[o + 2] - rb[2] - xb[o + 2]));
    }
  }
  return worst;
}
