/**
 * Reading a user's file (BVH or CLI JSON) or an example's JSON into a Source:
 * parsed, retargeted to the model's skeleton and fps, bones rescaled. Pure (no
 * DOM): it runs inside the parse worker (parse-worker.ts), never on the page's
 * thread, and is tested in Node. BVH: up axis, units and absolute channels
 * from the file, a T-pose first frame dropped, the lowest foot on the floor.
 * Every failure is a SourceError: one line naming the file.
 */
import { BvhError } from '../src/bvh/error';
import { importBvh } from '../src/bvh/index';
import type { Manifest } from '../src/manifest';
import { oneLine } from '../src/message';
import { MotionJsonError, checkBoneLengths, parseMotionJson, resampleClip } from '../src/motion-json';

/** Error shown to the user: one line, no stack, control characters escaped. */
export class SourceError extends Error {
  constructor(message: string) {
    super(oneLine(message));
    this.name = 'SourceError';
  }
}

/** A source's fields that come out of a file. */
export interface ParsedSource {
  kind: 'example' | 'bvh';
  label: string;
  frames: number;
  data: Float32Array;
  start: number;
  note?: string;
}

/**
 * Where a clip's observation window starts by default: at its first frame, which leaves
 * the longest real continuation (all of t_pred, or as much as a shorter clip has) for
 * the ground truth and ADE/FDE. (A BVH's T-pose frame 0 is already gone: the importer detects it.)
 */
export function defaultStart(_frames: number, _m: Manifest): number {
  return 0;
}

function checkLength(frames: number, m: Manifest, what: string, fps: number): void {
  if (frames < m.t_his) {
    const need = (m.t_his / m.fps).toFixed(2);
    throw new SourceError(`${what} is too short: ${frames} frame${frames === 1 ? '' : 's'} at ${m.fps} fps (${(frames / m.fps).toFixed(2)} s${fps !== m.fps ? `, from ${+fps.toFixed(3)} fps` : ''}); the model needs ${m.t_his} frames (${need} s) of observation.`);
  }
}

/** CLI JSON motion text to a source (bones checked against the model's: refused if the skeleton's size differs). */
export function jsonSource(text: string, m: Manifest, name: string, kind: ParsedSource['kind']): ParsedSource {
  let clip;
  try {
    const raw = parseMotionJson(text, m.joints, name);
    if (m.bone_lengths) checkBoneLengths(raw, m.parents, m.bone_lengths, name);
    clip = resampleClip(raw, m.fps);
  } catch (e) {
    if (e instanceof MotionJsonError) throw new SourceError(e.message.startsWith(`${name}:`) ? e.message : `${name}: ${e.message}`);
    throw e;
  }
  checkLength(clip.frames, m, name, m.fps);
  return { kind, label: name, frames: clip.frames, data: clip.data, start: defaultStart(clip.frames, m) };
}

/** A BVH (or, by its extension, CLI JSON) file's text to a source. */
export function parseSourceFile(text: string, fileName: string, m: Manifest): ParsedSource {
  if (/\.json$/i.test(fileName)) return jsonSource(text, m, fileName, 'bvh');
  try {
    const r = importBvh(text, m, { fps: m.fps, boneLengths: m.bone_lengths, floor: true });
    const mo = r.motion;
    if (mo.joints !== m.joints.length) throw new SourceError(`${fileName}: the importer returned ${mo.joints} joints, the model has ${m.joints.length}`);
    checkLength(mo.frames, m, fileName, r.sourceFps);
    const skipped = r.skippedFirstFrame ? '; T-pose frame 0 skipped' : '';
    const facing = r.facing === null ? '' : `, facing ${r.facing}°`;
    const note = `${r.sourceFrames} frames at ${+r.sourceFps.toFixed(3)} fps → ${mo.frames} at ${m.fps} fps; units ${r.units}, up ${r.upAxis}${facing}${skipped}`;
    return { kind: 'bvh', label: fileName, frames: mo.frames, data: mo.data, start: defaultStart(mo.frames, m), note };
  } catch (e) {
    if (e instanceof BvhError) throw new SourceError(`${fileName}: ${e.message}`);
    if (e instanceof SourceError) throw e;
    throw new SourceError(`${fileName} could not be read: ${e instanceof Error ? e.message : String(e)}`);
  }
}
