/**
 * Observation sources: built-in examples (CLI JSON), the user's BVH or JSON
 * file (through the core importer), a still rest pose, a still edited pose.
 * Everything comes out at the model's fps and skeleton as a `Source`.
 */
import { BvhError } from '../src/bvh/error';
import { forwardKinematics } from '../src/bvh/fk';
import { parseBvh } from '../src/bvh/parse';
import { retarget } from '../src/bvh/retarget';
import type { Manifest } from '../src/manifest';
import { MotionJsonError, parseMotionJson, resampleClip } from '../src/motion-json';
import { repeatFrame, restPose } from './skeleton';
import type { Source } from './state';

export interface ExampleRef {
  name: string;
  label: string;
  /** Path relative to the site root. */
  file: string;
}

/** Error shown to the user: one line, no stack. */
export class SourceError extends Error {
  constructor(message: string) {
    super(message);
    this.name = 'SourceError';
  }
}

/**
 * Where a clip's observation window starts by default: at the start when the
 * clip is long enough for a ground-truth continuation (after frame 0 for BVH,
 * where it is often a T-pose), else at its last t_his frames.
 */
export function defaultStart(frames: number, m: Manifest, skipFirst = false): number {
  const H = m.t_his, N = m.t_his + m.t_pred;
  if (skipFirst && frames >= N + 1) return 1;
  if (frames >= N) return 0;
  return Math.max(0, frames - H);
}

function checkLength(frames: number, m: Manifest, what: string, fps: number): void {
  if (frames < m.t_his) {
    const need = (m.t_his / m.fps).toFixed(2);
    throw new SourceError(`${what} is too short: ${frames} frame${frames === 1 ? '' : 's'} at ${m.fps} fps (${(frames / m.fps).toFixed(2)} s${fps !== m.fps ? `, from ${fps} fps` : ''}); the model needs ${m.t_his} frames (${need} s) of observation.`);
  }
}

export function restSource(m: Manifest): Source {
  const pose = restPose(m, m.bone_lengths);
  return { kind: 'rest', label: 'Rest pose (standing still)', frames: m.t_his, data: repeatFrame(pose, m.t_his), start: 0 };
}

export function poseSource(m: Manifest, pose: Float32Array): Source {
  return { kind: 'pose', label: 'Edited pose (still)', frames: m.t_his, data: repeatFrame(pose, m.t_his), start: 0 };
}

function fromJson(text: string, m: Manifest, name: string, kind: Source['kind']): Source {
  let clip;
  try {
    clip = resampleClip(parseMotionJson(text, m.joints, name), m.fps);
  } catch (e) {
    if (e instanceof MotionJsonError) throw new SourceError(e.message);
    throw e;
  }
  checkLength(clip.frames, m, name, m.fps);
  return { kind, label: name, frames: clip.frames, data: clip.data, start: defaultStart(clip.frames, m) };
}

export async function exampleSource(ref: ExampleRef, m: Manifest, baseUrl: string): Promise<Source> {
  let res: Response;
  try {
    res = await fetch(new URL(ref.file, baseUrl));
  } catch (e) {
    throw new SourceError(`could not load example ${ref.name}: ${(e as Error).message}`);
  }
  if (!res.ok) throw new SourceError(`could not load example ${ref.name}: HTTP ${res.status}`);
  return { ...fromJson(await res.text(), m, `${ref.name}.json`, 'example'), label: ref.label };
}

/** A BVH (or CLI JSON) file's text to a source: parsed, retargeted to the model's skeleton and fps, bones rescaled. */
export function fileSource(text: string, fileName: string, m: Manifest): Source {
  if (/\.json$/i.test(fileName)) return fromJson(text, m, fileName, 'bvh');
  try {
    const bvh = parseBvh(text);
    if (bvh.frames < 1) throw new SourceError(`${fileName} has no motion frames`);
    const fk = forwardKinematics(bvh);
    const r = retarget(fk, m, { fps: m.fps, boneLengths: m.bone_lengths });
    const mo = r.motion;
    if (mo.joints !== m.joints.length) throw new SourceError(`${fileName}: the importer returned ${mo.joints} joints, the model has ${m.joints.length}`);
    checkLength(mo.frames, m, fileName, bvh.fps);
    const note = `${bvh.frames} frames at ${+bvh.fps.toFixed(3)} fps → ${mo.frames} at ${m.fps} fps; units ${r.units}, up ${r.upAxis}`;
    return { kind: 'bvh', label: fileName, frames: mo.frames, data: mo.data, start: defaultStart(mo.frames, m, true), note };
  } catch (e) {
    if (e instanceof BvhError) throw new SourceError(`${fileName}: ${e.message}`);
    if (e instanceof SourceError) throw e;
    throw new SourceError(`${fileName} could not be read: ${e instanceof Error ? e.message : String(e)}`);
  }
}
