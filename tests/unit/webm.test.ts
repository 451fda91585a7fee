/**
 * The WebM (EBML) helpers of web/video.ts: reading the DocType, the frames'
 * timestamps and the Duration, and writing the Duration into a live
 * recording (Chromium's MediaRecorder leaves it out). The files here are
 * built byte by byte, as MediaRecorder lays them out.
 */
import { describe, expect, test } from 'vitest';
import { frameTimes, isWebm, webmDuration, withWebmDuration } from '../../web/video';

/** An EBML element: ID bytes, a size field of `sizeLen` bytes (or "unknown"), the data. */
function el(id: number[], data: Uint8Array | number[], sizeLen = 0, unknown = false): number[] {
  const d = Array.from(data);
  const len = sizeLen || (d.length < 127 ? 1 : d.length < 16383 ? 2 : 4);
  const size: number[] = [];
  if (unknown) {
    size.push(0x01, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff);
  } else {
    let v = d.length;
    for (let i = 0; i < len; i++) {
      size.unshift(v & 0xff);
      v = Math.floor(v / 256);
    }
    size[0] |= 0x80 >> (len - 1);
  }
  return [...id, ...size, ...d];
}
const uint = (v: number, n: number) => Array.from({ length: n }, (_, i) => (v >> (8 * (n - 1 - i))) & 0xff);
const text = (s: string) => Array.from(new TextEncoder().encode(s));
const f64 = (v: number) => {
  const b = new Uint8Array(8);
  new DataView(b.buffer).setFloat64(0, v);
  return Array.from(b);
};
/** A SimpleBlock of track 1 at `rel` ms from its cluster. */
const block = (rel: number, key: boolean) => el([0xa3], [0x81, ...uint(rel & 0xffff, 2), key ? 0x80 : 0x00, 1, 2, 3, 4]);
const cluster = (tc: number, rels: number[], unknown: boolean) => el([0x1f, 0x43, 0xb6, 0x75], [...el([0xe7], uint(tc, 2)), ...rels.flatMap((r, i) => block(r, i === 0))], 0, unknown);

function file(opts: { docType?: string; duration?: number; segmentKnown?: boolean; seekHead?: boolean; scale?: number; infoSizeLen?: number } = {}): Uint8Array {
  const header = el([0x1a, 0x45, 0xdf, 0xa3], [...el([0x42, 0x86], [1]), ...el([0x42, 0x82], text(opts.docType ?? 'webm'))]);
  const info = el([0x15, 0x49, 0xa9, 0x66], [
    ...el([0x2a, 0xd7, 0xb1], uint(opts.scale ?? 1_000_000, 3)),
    ...el([0x4d, 0x80], text('Chrome')),
    ...(opts.duration !== undefined ? el([0x44, 0x89], f64(opts.duration)) : []),
  ], opts.infoSizeLen ?? 1);
  const tracks = el([0x16, 0x54, 0xae, 0x6b], el([0xae], [...el([0xd7], [1]), ...el([0x86], text('V_VP8'))]));
  const seek = opts.seekHead ? el([0x11, 0x4d, 0x9b, 0x74], el([0x4d, 0xbb], [0x53, 0xab, 0x84, 0x15, 0x49, 0xa9, 0x66])) : [];
  // Chromium: clusters of unknown size; frames at 0, 40, ... ms, a second cluster from 1000 ms
  const body = [...seek, ...info, ...tracks, ...cluster(0, [0, 40, 80, 960], !opts.segmentKnown), ...cluster(1000, [0, 33, 487], !opts.segmentKnown)];
  return new Uint8Array([...header, ...el([0x18, 0x53, 0x80, 0x67], body, opts.segmentKnown ? 4 : 0, !opts.segmentKnown)]);
}

describe('WebM helpers', () => {
  test('DocType and frame timestamps of a live (unknown-size) recording', () => {
    const f = file();
    expect(isWebm(f)).toBe(true);
    expect(isWebm(file({ docType: 'matroska' }))).toBe(false);
    expect(isWebm(new Uint8Array([0x1a, 0x45, 0xdf]))).toBe(false);
    expect(webmDuration(f)).toBeNull();
    expect(frameTimes(f)).toEqual({ first: 0, last: 1.487, frames: 7 });
  });

  test('a Duration is appended to the Info and read back; the frames are untouched', () => {
    const f = file();
    const g = withWebmDuration(f, 2.5);
    expect(g.length).toBe(f.length + 11);
    expect(webmDuration(g)).toBeCloseTo(2.5, 9);
    expect(frameTimes(g)).toEqual(frameTimes(f));
    expect(isWebm(g)).toBe(true);
    // the bytes after the Info are the same
    expect(Array.from(g.subarray(g.length - 60))).toEqual(Array.from(f.subarray(f.length - 60)));
  });

  test('a known Segment size and a 2-byte Info size grow by 11 bytes; another TimecodeScale is honoured', () => {
    const f = file({ segmentKnown: true, infoSizeLen: 2, scale: 500_000 });
    const g = withWebmDuration(f, 1.25);
    expect(webmDuration(g)).toBeCloseTo(1.25, 9);
    // timestamps in units of 0.5 ms
    expect(frameTimes(g)).toEqual({ first: 0, last: 0.7435, frames: 7 });
    // the Segment's size field says its data now runs to the end of the file
    const segAt = f.findIndex((_, i) => f[i] === 0x18 && f[i + 1] === 0x53 && f[i + 2] === 0x80 && f[i + 3] === 0x67);
    const size = (b: Uint8Array) => ((b[segAt + 4] & 0x0f) << 24) | (b[segAt + 5] << 16) | (b[segAt + 6] << 8) | b[segAt + 7];
    expect(segAt + 8 + size(g)).toBe(g.length);
    expect(segAt + 8 + size(f)).toBe(f.length);
  });

  test('an existing Duration is overwritten in place', () => {
    const f = file({ duration: 99 });
    expect(webmDuration(f)).toBeCloseTo(0.099, 9);
    const g = withWebmDuration(f, 3);
    expect(g.length).toBe(f.length);
    expect(webmDuration(g)).toBeCloseTo(3, 9);
  });

  test('a file with a SeekHead (offsets the insert would move) or that is not EBML is returned unchanged', () => {
    const f = file({ seekHead: true });
    expect(withWebmDuration(f, 2)).toBe(f);
    const junk = new Uint8Array([1, 2, 3, 4, 5]);
    expect(withWebmDuration(junk, 2)).toBe(junk);
  });
});
