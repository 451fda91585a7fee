/**
 * Share links (src/share): round trips of all three modes with their measured
 * errors and sizes, every failure code, and fuzzing (random text, mutations,
 * and resealed mutations that reach the body parser).
 */
import { describe, expect, it } from 'vitest';
import type { Manifest } from '../../src/manifest';
import {
  decodeShare, encodeShare, payloadFromUrl, readShareHeader, sealEnvelope, shareUrl,
  SHARE_FORMAT, SHARE_LIMITS, ShareError, type ShareErrorCode, type SharedView,
} from '../../src/share/codec';
import { tinyManifest } from './fixtures';
import { dimsOf, maxAbs, maxDistance, sampleWorld, synthView } from './share-synth';

const man = tinyManifest();
const { H, N, L, C, J } = dimsOf(man);

const bytesOf = (s: string): Uint8Array => new Uint8Array(Buffer.from(s, 'base64url'));
const textOf = (b: Uint8Array): string => Buffer.from(b).toString('base64url');

/** Runs decodeShare and returns the ShareError it throws (failing if it returns or throws anything else). */
function failure(payload: string, manifests: Parameters<typeof decodeShare>[1] = man): ShareError {
  try {
    decodeShare(payload, manifests);
  } catch (e) {
    expect(e).toBeInstanceOf(ShareError);
    const se = e as ShareError;
    expect(se.name).toBe('ShareError');
    expect(se.message).not.toMatch(/internal error/);
    return se;
  }
  throw new Error('decodeShare accepted the payload');
}

function expectCode(payload: string, code: ShareErrorCode, re?: RegExp, manifests?: Parameters<typeof decodeShare>[1]): ShareError {
  const e = failure(payload, manifests);
  expect(e.code, e.message).toBe(code);
  if (re) expect(e.message).toMatch(re);
  return e;
}

// -------------------------------------------------- header fields, per the layout in codec.ts

interface Fields {
  version: number;
  id: Uint8Array;
  sha: Uint8Array;
  mode: number;
  sampler: number;
  steps: number;
  seed: number;
  K: number;
  shape: number[];
  flags: number;
  switchFrames?: number;
  M?: number;
  parts?: number;
  qCode: number;
  orders: number;
  tail: Uint8Array;
}

function parseFields(b: Uint8Array): Fields {
  let p = 9;
  const u8 = () => b[p++];
  const uvar = () => {
    let v = 0, mul = 1;
    for (;;) {
      const x = b[p++];
      v += (x & 127) * mul;
      if (x < 128) return v;
      mul *= 128;
    }
  };
  const idLen = u8();
  const id = b.slice(p, p + idLen); p += idLen;
  const sha = b.slice(p, p + 32); p += 32;
  const f: Partial<Fields> = { version: b[0], id, sha };
  f.mode = u8(); f.sampler = u8(); f.steps = uvar();
  f.seed = (b[p] | (b[p + 1] << 8) | (b[p + 2] << 16) | (b[p + 3] << 24)) >>> 0; p += 4;
  f.K = uvar();
  f.shape = [uvar(), uvar(), uvar(), uvar()];
  f.flags = u8();
  if (f.flags & 1) f.switchFrames = uvar();
  if (f.flags & 2) f.M = uvar();
  if (f.flags & 4) f.parts = uvar();
  f.qCode = uvar();
  f.orders = u8();
  f.tail = b.slice(p);
  return f as Fields;
}

function buildPayload(f: Fields): string {
  const out: number[] = [f.version, 0, 0, 0, 0, 0, 0, 0, 0, f.id.length, ...f.id, ...f.sha];
  const uvar = (v: number) => {
    while (v >= 128) { out.push((v % 128) | 128); v = Math.floor(v / 128); }
    out.push(v);
  };
  out.push(f.mode, f.sampler); uvar(f.steps);
  for (let i = 0; i < 4; i++) out.push(Math.floor(f.seed / 2 ** (8 * i)) & 255);
  uvar(f.K); f.shape.forEach(uvar); out.push(f.flags);
  if (f.switchFrames !== undefined) uvar(f.switchFrames);
  if (f.M !== undefined) uvar(f.M);
  if (f.parts !== undefined) uvar(f.parts);
  uvar(f.qCode); out.push(f.orders);
  const b = Uint8Array.from([...out, ...f.tail]);
  sealEnvelope(b);
  return textOf(b);
}

/** Re-seals a byte payload (valid CRCs), so the decoder has to look inside. */
function resealed(b: Uint8Array): string {
  const c = b.slice();
  sealEnvelope(c);
  return textOf(c);
}

// -------------------------------------------------- fixtures

const predict1 = synthView(man, { K: 1, seed: 11 });
const predict3 = synthView(man, { K: 3, seed: 12 });
const switch4 = synthView(man, { K: 4, mode: 'switch', seed: 13 });
const control4 = synthView(man, { K: 4, mode: 'control', seed: 14 });
const link1 = encodeShare(predict1, man);
const link3 = encodeShare(predict3, man);
const linkSwitch = encodeShare(switch4, man);
const linkControl = encodeShare(control4, man);

function checkRoundTrip(v: SharedView, s: string): { obs: number; world: number } {
  const back = decodeShare(s, man);
  expect(back.modelId).toBe(v.modelId);
  expect(back.modelSha256).toBe(v.modelSha256);
  expect(back.mode).toBe(v.mode);
  expect(back.sampler).toBe(v.sampler);
  expect(back.steps).toBe(v.steps);
  expect(back.seed).toBe(v.seed);
  expect(back.samples).toBe(v.samples);
  expect(back.switchFrames).toBe(v.switchFrames);
  expect(back.parts).toEqual(v.parts);
  expect(back.observation).toBeInstanceOf(Float32Array);
  expect(back.spectra).toBeInstanceOf(Float64Array);
  expect(back.spectra.length).toBe(v.samples * L * C);
  const obs = maxAbs(back.observation, v.observation);
  expect(obs).toBeLessThanOrEqual(0.05e-3 + 1e-7);
  expect(maxDistance(back.observation, v.observation)).toBeLessThan(0.1e-3);
  for (const k of ['target', 'reference'] as const) {
    if (v[k]) {
      expect(back[k]).toBeInstanceOf(Float64Array);
      expect(back[k]!.length).toBe(v[k]!.length);
      expect(maxAbs(back[k]!, v[k]!)).toBeLessThanOrEqual(0.05e-3 + 1e-9);
    } else {
      expect(back[k]).toBeUndefined();
    }
  }
  const world = maxDistance(sampleWorld(back, man), sampleWorld(v, man));
  expect(world).toBeLessThanOrEqual(1e-3);
  return { obs, world };
}

describe('share codec: round trips', () => {
  it('keeps every field of all three modes; world positions of every sample within 1 mm', () => {
    const rows: string[] = [];
    for (const [v, s] of [[predict1, link1], [predict3, link3], [switch4, linkSwitch], [control4, linkControl]] as const) {
      expect(s).toMatch(/^[A-Za-z0-9_-]+$/);
      const { obs, world } = checkRoundTrip(v, s);
      rows.push(`${v.mode} K=${v.samples}: ${s.length} chars, observation max |error| ${(obs * 1000).toFixed(4)} mm, samples max 3D error ${(world * 1000).toFixed(4)} mm`);
    }
    console.log(rows.join('\n'));
  });

  it('handles every sampler, seed extremes and steps, parts in manifest order', () => {
    const groups = Object.keys(man.groups);
    for (const [sampler, seed, steps] of [['ddim', 0, 1], ['dpmpp', 0xffffffff, 500], ['ddim', 0x80000000, 250]] as const) {
      const v: SharedView = { ...control4, sampler, seed, steps, parts: [groups[4], groups[1]] };
      const back = decodeShare(encodeShare(v, man), man);
      expect([back.sampler, back.seed, back.steps]).toEqual([sampler, seed, steps]);
      expect(back.parts).toEqual([groups[1], groups[4]]);
    }
    // a predict view may carry switch settings too; they come back
    const extra = decodeShare(encodeShare({ ...predict1, switchFrames: 7 }, man), man);
    expect(extra.switchFrames).toBe(7);
    expect(extra.target).toBeUndefined();
  });

  it('carries heldExact (flag 32) for control, only for control; a link without it decodes without it', () => {
    const exact = encodeShare({ ...control4, heldExact: true }, man);
    expect(parseFields(bytesOf(exact)).flags & 32).toBe(32);
    expect(decodeShare(exact, man).heldExact).toBe(true);
    expect(parseFields(bytesOf(linkControl)).flags & 32).toBe(0);
    expect('heldExact' in decodeShare(linkControl, man)).toBe(false);
    expect(() => encodeShare({ ...predict1, heldExact: true }, man)).toThrow(/heldExact is for control/);
    const p = parseFields(bytesOf(link1));
    expectCode(buildPayload({ ...p, flags: p.flags | 32 }), 'invalid', /held exactly outside control/);
  });

  it('carries the time grid in the sampler byte\'s high nibble: linear with 12 steps comes back; uniform leaves the byte as before', () => {
    for (const [grid, steps, sampler] of [['linear', 12, 'ddim'], ['quadratic', 7, 'dpmpp'], ['linear', 990, 'dpmpp'], ['signal', 6, 'ddim'], ['signal', 8, 'dpmpp']] as const) {
      const s = encodeShare({ ...control4, grid, steps, sampler }, man);
      const back = decodeShare(s, man);
      expect([back.grid, back.steps, back.sampler]).toEqual([grid, steps, sampler]);
      const f = parseFields(bytesOf(s));
      expect(f.sampler >> 4).toBe({ quadratic: 1, linear: 2, signal: 3 }[grid]);   // the frozen wire codes, not GRIDS' order
      expect(f.sampler & 15).toBe(sampler === 'ddim' ? 0 : 1);
      expect(maxDistance(sampleWorld(back, man), sampleWorld({ ...control4, grid, steps, sampler }, man))).toBeLessThanOrEqual(1e-3);
    }
    // uniform (named or absent) writes the byte links had before grids existed, and decodes without a grid
    expect(encodeShare({ ...predict3, grid: 'uniform' }, man)).toBe(link3);
    for (const l of [link1, link3, linkSwitch, linkControl]) expect(parseFields(bytesOf(l)).sampler >> 4).toBe(0);
    expect(decodeShare(link3, man).grid).toBeUndefined();
    expect('grid' in decodeShare(linkControl, man)).toBe(false);
  });

  it('carries the rigid-end flag (16): it comes back, and a link without it decodes as before', () => {
    const s = encodeShare({ ...predict3, rigidEnd: true }, man);
    const back = decodeShare(s, man);
    expect(back.rigidEnd).toBe(true);
    expect(parseFields(bytesOf(s)).flags & 16).toBe(16);
    // stored at least as finely as a plain link (finer where the rigid decode needs it)
    expect(maxDistance(sampleWorld(back, man), sampleWorld(predict3, man))).toBeLessThanOrEqual(1e-3);
    expect(s.length).toBeGreaterThanOrEqual(link3.length);
    expect(encodeShare({ ...predict3, rigidEnd: false }, man)).toBe(link3);
    expect('rigidEnd' in decodeShare(link3, man)).toBe(false);
  });
  it('checks the steps against the link\'s grid', () => {
    expect(() => encodeShare({ ...predict1, steps: 12 }, man)).toThrow(/steps must divide 1000/);
    expect(() => encodeShare({ ...predict1, steps: 12, grid: 'uniform' }, man)).toThrow(ShareError);
    expect(() => encodeShare({ ...predict1, steps: 991, grid: 'linear' }, man)).toThrow(/1\.\.990 on the linear grid/);
    expect(() => encodeShare({ ...predict1, grid: 'cubic' as never }, man)).toThrow(/grid must be one of uniform, quadratic, linear/);
    const f = parseFields(bytesOf(link1));
    // 12 steps are fine on the linear grid (index 2), not on the uniform one
    expect(decodeShare(buildPayload({ ...f, sampler: (2 << 4) | f.sampler, steps: 12 }), man).steps).toBe(12);
    expectCode(buildPayload({ ...f, steps: 12 }), 'invalid', /12 steps; steps must divide 1000/);
    expectCode(buildPayload({ ...f, sampler: (2 << 4) | f.sampler, steps: 991 }), 'invalid', /991 steps on the linear grid, which takes 1\.\.990/);
  });

  it('refuses an unknown grid with a clear error', () => {
    const f = parseFields(bytesOf(link1));
    for (const g of [4, 15]) {
      const e = expectCode(buildPayload({ ...f, sampler: (g << 4) | f.sampler }), 'invalid', new RegExp(`unknown time grid #${g}; this app knows uniform, quadratic, linear, signal`));
      expect(e.message).toMatch(/^this link holds an impossible setting/);
    }
    // an unknown sampler with a known grid is still the sampler's error
    expectCode(buildPayload({ ...f, sampler: (2 << 4) | 2 }), 'invalid', /unknown sampler/);
  });

  it('is deterministic and its header can be read without a manifest', () => {
    expect(encodeShare(predict3, man)).toBe(link3);
    const h = readShareHeader(link3);
    expect(h).toEqual({ version: SHARE_FORMAT, modelId: man.id, modelSha256: man.sha256, bytes: bytesOf(link3).length });
  });

  it('finds the manifest by list, map, function or itself', () => {
    const other = { ...man, id: 'other', sha256: 'a'.repeat(64) } as Manifest;
    for (const src of [man, [other, man], new Map([[other.id, other], [man.id, man]]), (id: string) => (id === man.id ? man : undefined)]) {
      expect(decodeShare(link1, src).samples).toBe(1);
    }
  });

  it('measures sizes for K = 1, 10, 50 (K = 10 within 16 KB)', () => {
    const rows: string[] = [];
    const sizes: Record<number, number> = {};
    for (const K of [1, 10, 50]) {
      for (const mode of ['predict', 'switch', 'control'] as const) {
        const v = synthView(man, { K, mode, seed: 100 + K });
        const s = encodeShare(v, man);
        const back = decodeShare(s, man);
        const world = maxDistance(sampleWorld(back, man), sampleWorld(v, man));
        expect(world).toBeLessThanOrEqual(1e-3);
        if (mode === 'predict') sizes[K] = s.length;
        rows.push(`K=${K} ${mode}: ${s.length} chars (${bytesOf(s).length} bytes, ${(bytesOf(s).length / K).toFixed(0)} B/sample), max 3D error ${(world * 1000).toFixed(3)} mm`);
      }
    }
    console.log(rows.join('\n'));
    expect(sizes[10]).toBeLessThanOrEqual(16 * 1024);
    expect(sizes[50]).toBeLessThanOrEqual(SHARE_LIMITS.payloadChars);
  });
});

describe('share codec: failures', () => {
  it('empty', () => {
    expectCode('', 'empty');
  });

  it('not base64url', () => {
    for (const s of ['#s=abc', 'abc=', 'ab cd', 'ab+c', 'ab/c', 'héllo', link1.slice(0, 40) + '.' + link1.slice(41)]) expectCode(s, 'format', /not a share link/);
    expect(() => decodeShare(42 as unknown as string, man)).toThrow(ShareError);
  });

  it('a newer version is recognised from the header alone', () => {
    const b = bytesOf(link1);
    b[0] = 3;
    b[4] = crc8Of(b.subarray(0, 4)); // the header check; the CRC-32 over the rest need not match
    const e = expectCode(textOf(b), 'version', /newer version of the app \(format 3; this app reads 1\)/);
    expect(e.message).toMatch(/format 3/);
    expectCode(textOf(b.slice(0, 20)), 'version');
    expectCode(resealed(Uint8Array.from([0, ...bytesOf(link1).slice(1)])), 'format');
  });

  it('truncated at every cut point', () => {
    for (let cut = 0; cut < link1.length; cut++) expectCode(link1.slice(0, cut), cut === 0 ? 'empty' : 'truncated');
    expectCode(link1.slice(0, 1000), 'truncated', /incomplete/);
  });

  it('a flipped byte anywhere, or a changed character anywhere', () => {
    const b = bytesOf(link1);
    for (let i = 0; i < b.length; i++) {
      const c = b.slice();
      c[i] ^= 1 << (i % 8);
      expectCode(textOf(c), 'corrupt');
      c[i] = b[i] ^ 0xff;
      expectCode(textOf(c), 'corrupt', /damaged/);
    }
    const alpha = 'ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_';
    for (let i = 0; i < link1.length; i++) {
      const ch = alpha[(alpha.indexOf(link1[i]) + 1 + (i % 63)) % 64];
      expectCode(link1.slice(0, i) + ch + link1.slice(i + 1), 'corrupt');
    }
    // extra characters
    expectCode(link1 + 'AAAA', 'corrupt');
  });

  it('another model, or another build of the same model', () => {
    const other = { ...man, id: 'other' } as Manifest;
    expectCode(link1, 'model', /this link is for model tiny, which this app does not have/, other);
    expectCode(link1, 'model', /does not have/, []);
    expectCode(link1, 'model', undefined, () => null);
    expectCode(link1, 'model', /different build of model tiny/, { ...man, sha256: '0'.repeat(64) } as Manifest);
    // a lookup that answers with the wrong model is not believed
    expectCode(link1, 'model', undefined, () => other);
  });

  it('counts and settings out of range', () => {
    const f = parseFields(bytesOf(linkControl));
    expect(f.K).toBe(4);
    expect(buildPayload(f)).toBe(linkControl);
    const cases: [Partial<Fields>, ShareErrorCode][] = [
      [{ mode: 3 }, 'invalid'], [{ sampler: 2 }, 'invalid'],
      [{ steps: 0 }, 'invalid'], [{ steps: 7 }, 'invalid'], [{ steps: 999 }, 'invalid'], [{ steps: 1000 }, 'invalid'], [{ steps: 2 ** 40 }, 'invalid'],
      [{ K: 0 }, 'invalid'], [{ K: 51 }, 'invalid'], [{ K: 1e9 }, 'invalid'],
      [{ shape: [H + 1, J, L, N - H] }, 'model'], [{ shape: [H, J - 1, L, N - H] }, 'model'], [{ shape: [H, J, 19, N - H] }, 'model'],
      [{ flags: f.flags | 64 }, 'invalid'],
      [{ switchFrames: 0, flags: f.flags | 1 }, 'invalid'], [{ switchFrames: N - H + 1, flags: f.flags | 1 }, 'invalid'],
      [{ parts: 0 }, 'invalid'], [{ parts: 32 }, 'invalid'], [{ parts: 2 ** 45 }, 'invalid'],
      [{ qCode: 0 }, 'invalid'], [{ qCode: 1_000_001 }, 'invalid'],
      [{ orders: 64 }, 'invalid'],
      [{ mode: 1 }, 'invalid'], // switch without a target
    ];
    for (const [patch, code] of cases) expectCode(buildPayload({ ...f, ...patch }), code);
    // model ids are plain ASCII names: nothing else comes out of a link
    expectCode(buildPayload({ ...f, id: new TextEncoder().encode('<b>') }), 'invalid', /model id/);
    expectCode(buildPayload({ ...f, id: new Uint8Array(0) }), 'corrupt');
    expect(() => encodeShare({ ...predict1, modelId: 'a b' }, { ...man, id: 'a b' } as Manifest)).toThrow(/cannot go in a link/);
    const s = parseFields(bytesOf(linkSwitch));
    for (const M of [0, N - H + 1]) expectCode(buildPayload({ ...s, M }), 'invalid');
    // a varint that never ends, or is not in its shortest form
    const head = bytesOf(link1).slice(0, 9 + 1 + 4 + 32);
    expectCode(resealed(Uint8Array.from([...head, 0, 0, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f, ...new Array(20).fill(0)])), 'corrupt', /too long/);
    expectCode(resealed(Uint8Array.from([...head, 0, 0, 0x80, 0x00, ...new Array(20).fill(0)])), 'corrupt', /shortest/);
    expectCode(resealed(Uint8Array.from([...head, 0, 0])), 'corrupt', /ends early/);
    expectCode(buildPayload({ ...f, tail: f.tail.slice(0, 10) }), 'corrupt', /end early/);
    expectCode(buildPayload({ ...f, tail: Uint8Array.from([...f.tail, 1, 2, 3]) }), 'corrupt', /after its numbers/);
  });

  it('an oversized payload is refused before it is parsed', () => {
    // 70 000 characters that are not even base64url: refused for size, not format, so before any parsing
    expectCode('!'.repeat(SHARE_LIMITS.payloadChars + 1), 'too-large', /too long/);
    expectCode('A'.repeat(10 * 1024 * 1024), 'too-large');
    // a header claiming more bytes than any link holds
    const b = bytesOf(link1);
    b[1] = 0xff; b[2] = 0xff; b[3] = 0xff;
    b[4] = crc8Of(b.subarray(0, 4));
    expectCode(textOf(b), 'corrupt', /claims/);
  });

  it('a small body that would decode to too much (the "zip bomb") is refused before decoding', () => {
    // K = 50 of a model with 600 joints: 50 x 20 x 1797 values, over the cap; the link holds only K = 1
    const bigJ = 600;
    const big = {
      ...man, id: 'big', joints: Array.from({ length: bigJ }, (_, i) => `j${i}`), parents: Array.from({ length: bigJ }, (_, i) => i - 1),
      channels: 3 * (bigJ - 1), groups: { a: [0] },
    } as Manifest;
    const small = { ...man, id: 'big', joints: big.joints.slice(0, J), parents: big.parents.slice(0, J), channels: C, groups: { a: [0] } } as Manifest;
    const s = encodeShare({ ...predict1, modelId: 'big' }, small);
    const f = parseFields(bytesOf(s));
    const patched = buildPayload({ ...f, K: 50, shape: [H, bigJ, L, N - H] });
    expectCode(patched, 'too-large', /decode to \d+ bytes/, big);
    // with K = 1 it is under the cap: the same tail is decoded, runs out of numbers, and is refused
    expect(['corrupt', 'invalid']).toContain(failure(buildPayload({ ...f, shape: [H, bigJ, L, N - H] }), big).code);
    // a one-byte body that claims 50 samples of the tiny model
    const t = parseFields(bytesOf(link1));
    expectCode(buildPayload({ ...t, K: 50, tail: Uint8Array.of(7) }), 'corrupt', /end early/);
    // the encoder refuses to make such a link
    let thrown: unknown;
    try {
      encodeShare({ ...predict1, modelId: 'big', samples: 50, observation: new Float32Array(H * bigJ * 3), spectra: new Float64Array(50 * L * 3 * (bigJ - 1)) }, big);
    } catch (e) {
      thrown = e;
    }
    expect((thrown as ShareError).code).toBe('too-large');
  });

  it('the encoder refuses views it cannot represent', () => {
    const bad: Partial<SharedView>[] = [
      { modelId: 'x' }, { modelSha256: 'b'.repeat(64) }, { mode: 'dance' as never }, { sampler: 'euler' as never },
      { steps: 3 }, { steps: 1000 }, { seed: -1 }, { seed: 2 ** 32 }, { seed: 1.5 }, { samples: 0 }, { samples: 51 },
      { observation: new Float32Array(10) }, { spectra: new Float64Array(10) },
      { observation: predict1.observation.map((v, i) => (i === 5 ? NaN : v)) },
      { spectra: predict1.spectra.map((v, i) => (i === 5 ? Infinity : v)) },
      { mode: 'switch' }, { mode: 'control' }, { parts: ['tail'] }, { switchFrames: 0 }, { switchFrames: N },
      { target: new Float64Array(C + 1) }, { target: new Float64Array((N - H + 1) * C) }, { reference: new Float64Array(C) },
    ];
    for (const patch of bad) expect(() => encodeShare({ ...predict1, ...patch }, man), JSON.stringify(Object.keys(patch))).toThrow(ShareError);
  });
});

/** CRC-8 (poly 0x07), written out here to build a header by hand. */
function crc8Of(b: Uint8Array): number {
  let c = 0;
  for (const x of b) {
    c ^= x;
    for (let k = 0; k < 8; k++) c = c & 0x80 ? ((c << 1) ^ 7) & 255 : (c << 1) & 255;
  }
  return c;
}

describe('share codec: fuzz', () => {
  const CODES = new Set(['empty', 'format', 'version', 'too-large', 'truncated', 'corrupt', 'model', 'invalid']);
  let seed = 12345;
  const rnd = (n: number) => {
    seed = (Math.imul(seed, 1664525) + 1013904223) >>> 0;
    return Math.floor((seed / 2 ** 32) * n);
  };
  const outcomes = new Map<string, number>();

  function attempt(s: string): void {
    let key: string;
    try {
      const v = decodeShare(s, man);
      // a valid view: sizes and numbers as promised
      expect(v.observation.length).toBe(H * J * 3);
      expect(v.spectra.length).toBe(v.samples * L * C);
      expect(v.samples).toBeGreaterThanOrEqual(1);
      expect(v.samples).toBeLessThanOrEqual(50);
      for (const a of [v.observation, v.spectra, v.target ?? [], v.reference ?? []]) for (let i = 0; i < a.length; i++) if (!Number.isFinite(a[i])) throw new Error('non-finite value');
      key = 'ok';
    } catch (e) {
      if (!(e instanceof ShareError)) throw new Error(`not a ShareError for ${JSON.stringify(s.slice(0, 80))}: ${String(e)}`);
      expect(CODES.has(e.code)).toBe(true);
      expect(e.message).not.toMatch(/internal error/);
      key = e.code;
    }
    outcomes.set(key, (outcomes.get(key) ?? 0) + 1);
  }

  it('2000 random strings', () => {
    const alpha = 'ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_';
    for (let i = 0; i < 2000; i++) {
      const n = rnd(i % 10 === 0 ? 3000 : 120);
      let s = '';
      for (let k = 0; k < n; k++) s += i % 7 === 0 ? String.fromCharCode(rnd(0x3000)) : alpha[rnd(64)];
      if (i % 5 === 0) s = link1.slice(0, 14) + s; // a plausible header
      attempt(s);
    }
  });

  it('2000 mutations of valid links, and 2000 resealed mutations that reach the body', () => {
    const links = [link1, link3, linkSwitch, linkControl];
    const mutate = (b: Uint8Array): Uint8Array => {
      const arr = Array.from(b);
      const edits = 1 + rnd(3);
      for (let e = 0; e < edits; e++) {
        const op = rnd(5), at = rnd(arr.length + 1);
        if (op === 0 && arr.length) arr[at % arr.length] ^= 1 << rnd(8);
        else if (op === 1) arr.splice(at, 0, rnd(256));
        else if (op === 2) arr.splice(at, 1 + rnd(4));
        else if (op === 3) arr.length = Math.min(arr.length, at);
        else if (arr.length) arr[at % arr.length] = rnd(256);
      }
      return Uint8Array.from(arr);
    };
    for (let i = 0; i < 2000; i++) {
      const s = links[i % 4];
      if (i % 2) attempt(textOf(mutate(bytesOf(s))));
      else {
        const a = s.split('');
        const op = rnd(4), at = rnd(a.length);
        if (op === 0) a.splice(at, 1);
        else if (op === 1) a.splice(at, 0, 'ABCxyz-_09'[rnd(10)]);
        else if (op === 2) a.length = at;
        else a[at] = 'QRSTqrst45'[rnd(10)];
        attempt(a.join(''));
      }
    }
    for (let i = 0; i < 2000; i++) {
      const b = mutate(bytesOf(links[i % 4]));
      if (b.length < 9) continue;
      b[0] = 1;
      attempt(resealed(b));
    }
    console.log('fuzz outcomes:', Object.fromEntries(outcomes));
  });
});

describe('share URLs', () => {
  it('puts the payload in the fragment and reads it back', () => {
    expect(shareUrl('https://x.org/app/', 'abc')).toBe('https://x.org/app/#s=abc');
    expect(shareUrl('https://x.org/app/?m=1#old', 'abc')).toBe('https://x.org/app/?m=1#s=abc');
    expect(payloadFromUrl(shareUrl('https://x.org/', link1))).toBe(link1);
    expect(payloadFromUrl('https://x.org/#v=2&s=abc')).toBe('abc');
    expect(payloadFromUrl('#s=ab\ncd ef')).toBe('abcdef');
    expect(payloadFromUrl('#s=')).toBe('');
    expect(payloadFromUrl('https://x.org/?s=abc')).toBeNull();
    expect(payloadFromUrl('https://x.org/#t=abc')).toBeNull();
    expectCode(payloadFromUrl('https://x.org/#s=')!, 'empty');
  });
});
