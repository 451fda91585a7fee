/**
 * Adaptive binary range coder (LZMA's: 32-bit range, carry through a cache
 * byte; here with 15-bit probabilities that adapt by 1/(n + 1.5) on their n-th
 * use, settling at 1/40) and, on top of it, an adaptive Exp-Golomb coder for
 * signed integers with caller-chosen contexts.
 *
 * Only integer arithmetic on values below 2^53, so encoder and decoder agree on
 * every engine. The decoder never reads outside its buffer (bytes past the end
 * read as 0) and reports how far it read: a whole stream is read exactly to
 * its last byte (overrun 0, unread 0).
 *
 * Share-link format 1 depends on every constant here.
 */

const TOP = 2 ** 24;
const PROB_BITS = 15;
const PROB_ONE = 1 << PROB_BITS;
const PROB_MIN = 31, PROB_MAX = PROB_ONE - 31;
/** Adaptation: the n-th update of a probability moves it by 1/(n + 1.5) of the way, down to 1/RATE_LIMIT. */
const RATE_LIMIT = 40;
const RECIP = Int32Array.from({ length: RATE_LIMIT + 1 }, (_, n) => Math.floor(65536 / Math.min(n + 1.5, RATE_LIMIT)));

/** A set of adaptive bit probabilities with their update counts. */
export class Probs {
  readonly p: Uint16Array;
  readonly n: Uint8Array;
  constructor(size: number) {
    this.p = new Uint16Array(size).fill(PROB_ONE >>> 1);
    this.n = new Uint8Array(size);
  }
}

/** Probability of a 0, after seeing bit b. Integer arithmetic only. */
function adapt(pr: Probs, i: number, b: number): void {
  const p = pr.p[i], n = pr.n[i];
  const target = b ? 0 : PROB_ONE;
  let q = p + (((target - p) * RECIP[n]) >> 16);
  if (q < PROB_MIN) q = PROB_MIN;
  else if (q > PROB_MAX) q = PROB_MAX;
  pr.p[i] = q;
  if (n < RATE_LIMIT) pr.n[i] = n + 1;
}
/** Largest exponent (bit length - 1) of a magnitude the integer coder carries. */
export const MAX_EXP = 52;

export class RangeEncoder {
  private low = 0; // < 2^33
  private range = 0xffffffff;
  private cache = 0;
  private cacheSize = 1;
  private out: number[] = [];

  bit(probs: Probs, i: number, b: number): void {
    const bound = (this.range >>> PROB_BITS) * probs.p[i];
    if (b === 0) {
      this.range = bound;
    } else {
      this.low += bound;
      this.range -= bound;
    }
    adapt(probs, i, b);
    while (this.range < TOP) {
      this.range = (this.range * 256) >>> 0;
      this.shiftLow();
    }
  }

  /** `n` equiprobable bits of v (n <= 30), most significant first. */
  direct(v: number, n: number): void {
    for (let k = n - 1; k >= 0; k--) {
      this.range = this.range >>> 1;
      if ((v >>> k) & 1) this.low += this.range;
      while (this.range < TOP) {
        this.range = (this.range * 256) >>> 0;
        this.shiftLow();
      }
    }
  }

  private shiftLow(): void {
    if (this.low < 0xff000000 || this.low >= 2 ** 32) {
      const carry = this.low >= 2 ** 32 ? 1 : 0;
      let c = this.cache;
      do {
        this.out.push((c + carry) & 255);
        c = 255;
      } while (--this.cacheSize !== 0);
      this.cache = Math.floor(this.low / TOP) & 255;
    }
    this.cacheSize++;
    this.low = (this.low % TOP) * 256;
  }

  finish(): Uint8Array {
    for (let i = 0; i < 5; i++) this.shiftLow();
    // the first byte is always 0 (the initial cache); drop it
    return Uint8Array.from(this.out.slice(1));
  }
}

export class RangeDecoder {
  private range = 0xffffffff;
  private code = 0;
  private pos: number;

  constructor(private readonly buf: Uint8Array, start = 0, private readonly end = buf.length) {
    this.pos = start;
    for (let i = 0; i < 4; i++) this.code = ((this.code * 256) + this.next()) >>> 0;
  }

  private next(): number {
    const b = this.pos < this.end ? this.buf[this.pos] : 0;
    this.pos++;
    return b;
  }

  /** Bytes consumed past the end of the buffer (0 for a whole stream). */
  get overrun(): number {
    return Math.max(0, this.pos - this.end);
  }

  /** Bytes of the buffer not consumed. */
  get unread(): number {
    return Math.max(0, this.end - this.pos);
  }

  bit(probs: Probs, i: number): number {
    const bound = (this.range >>> PROB_BITS) * probs.p[i];
    let b: number;
    if (this.code < bound) {
      this.range = bound;
      b = 0;
    } else {
      this.code -= bound;
      this.range -= bound;
      b = 1;
    }
    adapt(probs, i, b);
    while (this.range < TOP) {
      this.range = (this.range * 256) >>> 0;
      this.code = ((this.code * 256) + this.next()) >>> 0;
    }
    return b;
  }

  direct(n: number): number {
    let v = 0;
    for (let k = 0; k < n; k++) {
      this.range = this.range >>> 1;
      let b = 0;
      if (this.code >= this.range) {
        this.code -= this.range;
        b = 1;
      }
      v = v * 2 + b;
      while (this.range < TOP) {
        this.range = (this.range * 256) >>> 0;
        this.code = ((this.code * 256) + this.next()) >>> 0;
      }
    }
    return v;
  }
}

/** Probabilities of one integer context: zero flag, sign, exponent ladder, top mantissa bits. */
const EXP_SLOTS = MAX_EXP + 1;
const ADAPTIVE_MANTISSA = 2;
const CTX_SIZE = 2 + EXP_SLOTS + EXP_SLOTS * 3;

/**
 * Signed integers as: zero? sign, exponent e = floor(log2 |v|) in unary, then the
 * e bits below the leading one (the top ADAPTIVE_MANTISSA of them modelled, the
 * rest direct). Each context learns its own distribution.
 */
export class IntModel {
  readonly probs: Probs;
  constructor(readonly contexts: number) {
    this.probs = new Probs(contexts * CTX_SIZE);
  }
}

export function encodeInt(enc: RangeEncoder, m: IntModel, ctx: number, v: number): void {
  const p = m.probs, o = ctx * CTX_SIZE;
  if (v === 0) {
    enc.bit(p, o, 0);
    return;
  }
  enc.bit(p, o, 1);
  enc.bit(p, o + 1, v < 0 ? 1 : 0);
  const a = Math.abs(v);
  if (!Number.isSafeInteger(a)) throw new RangeError(`integer out of range: ${v}`);
  let e = 0;
  while (a >= 2 ** (e + 1)) e++;
  for (let k = 0; k < e; k++) enc.bit(p, o + 2 + k, 1);
  if (e < MAX_EXP) enc.bit(p, o + 2 + e, 0);
  // mantissa: a - 2^e, e bits, most significant first
  let rest = a - 2 ** e;
  let node = 1;
  for (let k = e - 1; k >= 0; k--) {
    const b = Math.floor(rest / 2 ** k) & 1;
    const modelled = e - 1 - k;
    if (modelled < ADAPTIVE_MANTISSA) {
      enc.bit(p, o + 2 + EXP_SLOTS + e * 3 + node - 1, b);
      node = node * 2 + b;
    } else if (k >= 30) {
      enc.direct(b, 1);
    } else {
      enc.direct(rest % 2 ** (k + 1), k + 1);
      break;
    }
    rest -= b * 2 ** k;
  }
}

export function decodeInt(dec: RangeDecoder, m: IntModel, ctx: number): number {
  const p = m.probs, o = ctx * CTX_SIZE;
  if (dec.bit(p, o) === 0) return 0;
  const neg = dec.bit(p, o + 1) === 1;
  let e = 0;
  while (e < MAX_EXP && dec.bit(p, o + 2 + e) === 1) e++;
  let a = 2 ** e;
  let node = 1;
  for (let k = e - 1; k >= 0; k--) {
    const modelled = e - 1 - k;
    if (modelled < ADAPTIVE_MANTISSA) {
      const b = dec.bit(p, o + 2 + EXP_SLOTS + e * 3 + node - 1);
      node = node * 2 + b;
      a += b * 2 ** k;
    } else if (k >= 30) {
      a += dec.direct(1) * 2 ** k;
    } else {
      a += dec.direct(k + 1);
      break;
    }
  }
  return neg ? -a : a;
}
