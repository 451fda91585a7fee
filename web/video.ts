/**
 * A video of the playback: the 3D canvas recorded as WebM (canvas.captureStream
 * + MediaRecorder) while the timeline plays once from its first frame to its
 * last at 1x, then saved as a download.
 *
 * Chromium's MediaRecorder writes a live WebM: no Duration in the Segment's
 * Info, so players show no length and cannot seek. `withWebmDuration` writes
 * it (the playback's length, or the last frame's timestamp if later) into the file; the EBML
 * helpers here are pure and tested in Node (tests/unit/webm.test.ts).
 */
import { download, fileStem } from './export';
import { playhead, type Store, timelineLength } from './state';

/**
 * Read by the view: while `active` it draws every frame (no software-GL
 * throttle, no pause while sampling) at most `maxWidth` pixels wide; `redraw`
 * asks it for one more frame (it clears the flag).
 */
export const recording = { active: false, maxWidth: 720, redraw: false };

// ------------------------------------------------------------ EBML (WebM) helpers

const ID = { EBML: 0x1a45dfa3, Segment: 0x18538067, Info: 0x1549a966, TimecodeScale: 0x2ad7b1, Duration: 0x4489, SeekHead: 0x114d9b74, Cluster: 0x1f43b675, Timecode: 0xe7, SimpleBlock: 0xa3, BlockGroup: 0xa0, Block: 0xa1, DocType: 0x4282 };

interface El {
  id: number;
  /** Offset of the element's ID, of its size field, and of its data. */
  start: number;
  sizeAt: number;
  dataAt: number;
  sizeLen: number;
  /** Data size in bytes; -1 for "unknown" (a live stream's Segment or Cluster). */
  size: number;
}

function vintLen(b: number): number {
  for (let n = 1; n <= 8; n++) if (b & (0x100 >> n)) return n;
  return 0;
}

/** The element that starts at `at`, or null if the bytes there are not one. */
export function readElement(buf: Uint8Array, at: number): El | null {
  if (at >= buf.length) return null;
  const il = vintLen(buf[at]);
  if (!il || il > 4 || at + il >= buf.length) return null;
  let id = 0;
  for (let i = 0; i < il; i++) id = id * 256 + buf[at + i];
  const sizeAt = at + il;
  const sl = vintLen(buf[sizeAt]);
  if (!sl || sizeAt + sl > buf.length) return null;
  let size = buf[sizeAt] & (0xff >> sl);
  let allOnes = size === 0xff >> sl;
  for (let i = 1; i < sl; i++) {
    size = size * 256 + buf[sizeAt + i];
    if (buf[sizeAt + i] !== 0xff) allOnes = false;
  }
  return { id, start: at, sizeAt, dataAt: sizeAt + sl, sizeLen: sl, size: allOnes ? -1 : size };
}

/** Children of the element (or of the whole buffer): stops at an element of unknown size (it runs to the end). */
function children(buf: Uint8Array, from: number, to: number): El[] {
  const out: El[] = [];
  let at = from;
  while (at < to) {
    const e = readElement(buf, at);
    if (!e) break;
    out.push(e);
    if (e.size < 0) break;
    at = e.dataAt + e.size;
  }
  return out;
}

const uint = (buf: Uint8Array, at: number, n: number) => {
  let v = 0;
  for (let i = 0; i < n; i++) v = v * 256 + buf[at + i];
  return v;
};

function float(buf: Uint8Array, e: El): number {
  const dv = new DataView(buf.buffer, buf.byteOffset + e.dataAt, e.size);
  return e.size === 4 ? dv.getFloat32(0) : dv.getFloat64(0);
}

/** The EBML header's DocType, the Segment and its Info, or null when this is not an EBML file with a Segment. */
function layout(buf: Uint8Array): { docType: string; segment: El; info: El | null; scale: number } | null {
  const top = children(buf, 0, buf.length);
  const head = top[0];
  if (!head || head.id !== ID.EBML) return null;
  const dt = children(buf, head.dataAt, head.dataAt + head.size).find((e) => e.id === ID.DocType);
  const docType = dt ? new TextDecoder().decode(buf.subarray(dt.dataAt, dt.dataAt + dt.size)) : '';
  const segment = top.find((e) => e.id === ID.Segment);
  if (!segment) return null;
  const end = segment.size < 0 ? buf.length : segment.dataAt + segment.size;
  const info = children(buf, segment.dataAt, end).find((e) => e.id === ID.Info) ?? null;
  const ts = info ? children(buf, info.dataAt, info.dataAt + info.size).find((e) => e.id === ID.TimecodeScale) : undefined;
  return { docType, segment, info, scale: ts ? uint(buf, ts.dataAt, ts.size) : 1_000_000 };
}

/** The file's Duration in seconds (Segment > Info > Duration x TimecodeScale), or null if it has none. */
export function webmDuration(buf: Uint8Array): number | null {
  const l = layout(buf);
  if (!l?.info) return null;
  const d = children(buf, l.info.dataAt, l.info.dataAt + l.info.size).find((e) => e.id === ID.Duration);
  return d ? (float(buf, d) * l.scale) / 1e9 : null;
}

/** The first and the latest frame timestamps in the file (seconds): each Cluster's Timecode plus its blocks' relative ones. */
export function frameTimes(buf: Uint8Array): { first: number; last: number; frames: number } | null {
  const l = layout(buf);
  if (!l) return null;
  const end = l.segment.size < 0 ? buf.length : l.segment.dataAt + l.segment.size;
  let first = Infinity, last = -Infinity, frames = 0;
  let at = l.segment.dataAt;
  while (at < end) {
    const e = readElement(buf, at);
    if (!e) break;
    if (e.id === ID.Cluster) {
      const cend = e.size < 0 ? end : e.dataAt + e.size;
      let base = 0;
      let p = e.dataAt;
      while (p < cend) {
        const c = readElement(buf, p);
        if (!c || c.size < 0 || c.id === ID.Cluster) break; // an unknown-size cluster ends where the next starts
        if (c.id === ID.Timecode) base = uint(buf, c.dataAt, c.size);
        const block = c.id === ID.SimpleBlock ? c : c.id === ID.BlockGroup ? children(buf, c.dataAt, c.dataAt + c.size).find((x) => x.id === ID.Block) : undefined;
        if (block) {
          const tl = vintLen(buf[block.dataAt]);
          const rel = new DataView(buf.buffer, buf.byteOffset + block.dataAt + tl, 2).getInt16(0);
          const t = ((base + rel) * l.scale) / 1e9;
          first = Math.min(first, t);
          last = Math.max(last, t);
          frames++;
        }
        p = c.dataAt + c.size;
      }
      if (p <= e.dataAt) break;
      at = e.size < 0 ? p : cend;
      continue;
    }
    if (e.size < 0) break;
    at = e.dataAt + e.size;
  }
  return frames ? { first, last, frames } : null;
}

/** An EBML size field of exactly `len` bytes for `size`, or null if it does not fit. */
function sizeField(size: number, len: number): Uint8Array | null {
  if (size >= 2 ** (7 * len) - 1) return null;
  const out = new Uint8Array(len);
  let v = size;
  for (let i = len - 1; i >= 0; i--) {
    out[i] = v & 0xff;
    v = Math.floor(v / 256);
  }
  out[0] |= 0x80 >> (len - 1);
  return out;
}

/**
 * The file with its Duration set to `seconds`: overwritten where there is one,
 * else a Duration element appended to the Info (its size, and the Segment's when
 * known, grow by 11 bytes). Returns the input unchanged when it is not a WebM
 * this can edit safely (no Info, or a SeekHead whose offsets the insert would
 * move).
 */
export function withWebmDuration(buf: Uint8Array, seconds: number): Uint8Array {
  const l = layout(buf);
  if (!l?.info || !(seconds >= 0)) return buf;
  const value = (seconds * 1e9) / l.scale;
  const infoKids = children(buf, l.info.dataAt, l.info.dataAt + l.info.size);
  const old = infoKids.find((e) => e.id === ID.Duration);
  if (old && (old.size === 4 || old.size === 8)) {
    const out = buf.slice();
    const dv = new DataView(out.buffer, old.dataAt, old.size);
    if (old.size === 4) dv.setFloat32(0, value);
    else dv.setFloat64(0, value);
    return out;
  }
  const segEnd = l.segment.size < 0 ? buf.length : l.segment.dataAt + l.segment.size;
  if (children(buf, l.segment.dataAt, segEnd).some((e) => e.id === ID.SeekHead)) return buf;
  const dur = new Uint8Array(11);
  dur.set([0x44, 0x89, 0x88]);
  new DataView(dur.buffer).setFloat64(3, value);
  const infoSize = sizeField(l.info.size + 11, l.info.sizeLen);
  const segSize = l.segment.size < 0 ? buf.subarray(l.segment.sizeAt, l.segment.dataAt) : sizeField(l.segment.size + 11, l.segment.sizeLen);
  if (!infoSize || !segSize) return buf;
  const infoEnd = l.info.dataAt + l.info.size;
  const out = new Uint8Array(buf.length + 11);
  out.set(buf.subarray(0, infoEnd));
  out.set(segSize, l.segment.sizeAt);
  out.set(infoSize, l.info.sizeAt);
  out.set(dur, infoEnd);
  out.set(buf.subarray(infoEnd), infoEnd + 11);
  return out;
}

/** Whether the bytes start with an EBML header whose DocType is webm. */
export function isWebm(buf: Uint8Array): boolean {
  return layout(buf)?.docType === 'webm';
}

// ------------------------------------------------------------ recording

const TYPES = ['video/webm;codecs=vp8', 'video/webm;codecs=vp9', 'video/webm'];

/** Why this browser cannot record the canvas, or null when it can. */
export function videoUnsupported(canvas: HTMLCanvasElement | null): string | null {
  if (!canvas) return 'There is no 3D view to record (WebGL did not start).';
  if (typeof MediaRecorder === 'undefined' || typeof canvas.captureStream !== 'function') return 'This browser cannot record video (no MediaRecorder or canvas.captureStream).';
  if (!TYPES.some((t) => MediaRecorder.isTypeSupported(t))) return 'This browser cannot record WebM video.';
  return null;
}

/**
 * Record one playback of the timeline (first to last frame, 1x) and download it
 * as `<stem>.webm`. `progress` gets the seconds recorded (null when done).
 * Errors go to the prediction's error line; the playhead is put back.
 */
export async function exportVideo(store: Store, progress: (sec: number | null, total: number) => void): Promise<void> {
  const s = store.get();
  const m = s.manifest, t = s.track;
  if (recording.active) return;
  if (!m || !t?.samples) return void store.set({ predictError: 'Predict first: the video plays the samples on screen.' });
  const canvas = document.querySelector<HTMLCanvasElement>('canvas[data-testid="canvas"]');
  const why = videoUnsupported(canvas);
  if (why) return void store.set({ predictError: why });
  const n = timelineLength(t, false);
  const fps = m.fps;
  const total = n / fps;
  const type = TYPES.find((x) => MediaRecorder.isTypeSupported(x))!;
  const frame = () => new Promise<void>((res) => requestAnimationFrame(() => res()));
  const saved = { frame: playhead.frame, playing: playhead.playing };
  recording.active = true;
  playhead.playing = false;
  playhead.frame = 0;
  // the view resizes its drawing buffer for the recording and draws frame 0
  await frame();
  await frame();
  const stream = canvas!.captureStream(Math.min(60, fps));
  const chunks: Blob[] = [];
  let rec: MediaRecorder;
  try {
    rec = new MediaRecorder(stream, { mimeType: type, videoBitsPerSecond: 3_000_000 });
  } catch (e) {
    stream.getTracks().forEach((x) => x.stop());
    recording.active = false;
    playhead.frame = saved.frame;
    playhead.playing = saved.playing;
    return void store.set({ predictError: `Video recording failed to start: ${e instanceof Error ? e.message : String(e)}` });
  }
  rec.ondataavailable = (e) => { if (e.data.size) chunks.push(e.data); };
  const stopped = new Promise<void>((res) => { rec.onstop = () => res(); });
  const track = stream.getVideoTracks()[0] as MediaStreamTrack & { requestFrame?: () => void };
  try {
    // frame 0 at the file's time 0: the recorder starts with the first frame it gets (frame 0, held until then); the
    // playback's clock starts at that moment, which the start event's timeStamp tells even when it is dispatched late
    const asked = performance.now();
    const started = new Promise<number>((res) => { rec.onstart = (e) => res(e.timeStamp); });
    rec.start(250);
    recording.redraw = true;
    track.requestFrame?.();
    const at = await Promise.race([started, new Promise<number>((res) => setTimeout(() => res(NaN), 1500))]);
    const t0 = at >= asked && at <= performance.now() ? at : performance.now();
    // the playhead follows the clock; the recording ends on a timer at the playback's end, with the last frame captured
    // once more then, so the file's last timestamp is the end even when a slow renderer draws few frames
    let raf = 0;
    const tick = () => {
      const sec = (performance.now() - t0) / 1000;
      playhead.frame = Math.min(n - 1, sec * fps);
      progress(Math.min(sec, total), total);
      raf = requestAnimationFrame(tick);
    };
    raf = requestAnimationFrame(tick);
    await new Promise<void>((res) => setTimeout(res, Math.max(0, t0 + total * 1000 - performance.now())));
    cancelAnimationFrame(raf);
    playhead.frame = n - 1;
    // the view draws the last frame on the next animation frame; the capture is asked for after that draw
    recording.redraw = true;
    await frame();
    track.requestFrame?.();
    await new Promise<void>((res) => setTimeout(res, 60));
    rec.stop();
    await stopped;
  } finally {
    stream.getTracks().forEach((x) => x.stop());
    recording.active = false;
    recording.redraw = false;
    playhead.frame = saved.frame;
    playhead.playing = saved.playing;
    progress(null, total);
  }
  const raw = new Uint8Array(await new Blob(chunks, { type }).arrayBuffer());
  // the recording spans the playback from its first frame (time 0) to its end: the last frame captured stays on screen
  // until then (a slow renderer or a late capture of the final frame leaves the last timestamp before the end)
  const ft = frameTimes(raw);
  const bytes = ft ? withWebmDuration(raw, Math.max(ft.last - ft.first, total)) : raw;
  download(`${fileStem(store.get())}.webm`, bytes as BlobPart, 'video/webm');
}
