/** The share codec's building blocks: base64url, CRCs, varints, the range coder. */
import { describe, expect, it } from 'vitest';
import { ByteReader, ByteWriter, crc32, crc8, fromBase64Url, toBase64Url } from '../../src/share/bytes';
import { ShareError } from '../../src/share/error';
import { IntModel, RangeDecoder, RangeEncoder, decodeInt, encodeInt } from '../../src/share/range';
import { bucket } from '../../src/share/streams';

let seed = 7;
const rnd = (n: number) => {
  seed = (Math.imul(seed, 1664525) + 1013904223) >>> 0;
  return Math.floor((seed / 2 ** 32) * n);
};

describe('base64url', () => {
  it('matches Node for every length 0..64 and flags non-canonical text', () => {
    for (let n = 0; n <= 64; n++) {
      const b = Uint8Array.from({ length: n }, () => rnd(256));
      const s = toBase64Url(b);
      expect(s).toBe(Buffer.from(b).toString('base64url'));
      const d = fromBase64Url(s);
      expect(Array.from(d.bytes)).toEqual(Array.from(b));
      expect(d.canonical).toBe(true);
    }
    expect(fromBase64Url('AAB').canonical).toBe(false); // padding bits set
    expect(fromBase64Url('AAAAA').canonical).toBe(false); // a dangling character
    expect(() => fromBase64Url('AA=A')).toThrow(ShareError);
    expect(() => fromBase64Url('AA\u00e9A')).toThrow(/unexpected character/);
  });
});

describe('checksums', () => {
  it('standard check values', () => {
    const t = new TextEncoder().encode('123456789');
    expect(crc32(t)).toBe(0xcbf43926);
    expect(crc8(t)).toBe(0xf4);
    expect(crc32(t, 4, 9, crc32(t, 0, 4))).toBe(0xcbf43926);
  });
});

describe('varints', () => {
  it('round-trip safe integers, refuse overlong and unfinished ones', () => {
    const vals = [0, 1, 127, 128, 300, 2 ** 31, 2 ** 32 + 5, 2 ** 52 - 1];
    const w = new ByteWriter();
    for (const v of vals) {
      w.uvar(v);
      w.svar(v);
      w.svar(-v);
    }
    w.uvar(2 ** 53 - 1);
    const r = new ByteReader(w.finish());
    for (const v of vals) {
      expect(r.uvar()).toBe(v);
      expect(r.svar()).toBe(v);
      expect(r.svar()).toBe(-v || 0);
    }
    expect(r.uvar()).toBe(2 ** 53 - 1);
    expect(r.left).toBe(0);
    expect(() => r.u8()).toThrow(/ends early/);
    expect(() => new ByteReader(Uint8Array.of(0x80, 0)).uvar()).toThrow(/shortest/);
    expect(() => new ByteReader(new Uint8Array(9).fill(0xff)).uvar()).toThrow(/too long/);
    expect(() => new ByteWriter().uvar(-1)).toThrow(RangeError);
  });
});

describe('range coder', () => {
  it('round-trips integers of every scale and reads exactly what was written', () => {
    for (let trial = 0; trial < 300; trial++) {
      const n = rnd(300);
      const scale = [0, 1, 5, 1000, 2 ** 30, 2 ** 52][trial % 6];
      const vals = Array.from({ length: n }, () => (rnd(2) ? 1 : -1) * Math.min(2 ** 53 - 1, Math.floor((rnd(1 << 30) / 2 ** 30) * scale * (rnd(10) ? 1 : 2))) + 0);
      if (trial === 5) vals.push(2 ** 53 - 1, -(2 ** 53 - 1));
      const m = new IntModel(3), enc = new RangeEncoder();
      vals.forEach((v, i) => encodeInt(enc, m, i % 3, v));
      const bytes = enc.finish();
      const m2 = new IntModel(3), dec = new RangeDecoder(bytes);
      vals.forEach((v, i) => expect(decodeInt(dec, m2, i % 3)).toBe(v));
      expect([dec.overrun, dec.unread]).toEqual([0, 0]);
    }
  });

  it('decodes random bytes into safe integers without throwing', () => {
    for (let trial = 0; trial < 200; trial++) {
      const b = Uint8Array.from({ length: rnd(64) }, () => rnd(256));
      const m = new IntModel(2), dec = new RangeDecoder(b);
      for (let i = 0; i < 200; i++) expect(Number.isSafeInteger(decodeInt(dec, m, i % 2))).toBe(true);
    }
  });

  it('buckets are half octaves', () => {
    expect([0, 0.99, 1, 1.49, 1.5, 2, 3, 4, 6, 8, 1e30].map(bucket)).toEqual([0, 0, 1, 1, 2, 3, 4, 5, 6, 7, 47]);
  });
});
