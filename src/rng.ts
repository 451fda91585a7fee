/**
 * Seeded random numbers: xoshiro128** seeded by splitmix32, normals by
 * Box-Muller. Same seed, same stream, on every platform.
 */

export class Rng {
  private s: Uint32Array;
  private spare: number | null = null;

  constructor(seed: number) {
    if (!Number.isFinite(seed)) throw new RangeError(`seed must be a finite number, got ${seed}`);
    let x = (Math.trunc(seed) >>> 0) ^ 0x9e3779b9;
    this.s = new Uint32Array(4);
    for (let i = 0; i < 4; i++) {
      // splitmix32
      x = (x + 0x9e3779b9) >>> 0;
      let z = x;
      z = Math.imul(z ^ (z >>> 16), 0x85ebca6b) >>> 0;
      z = Math.imul(z ^ (z >>> 13), 0xc2b2ae35) >>> 0;
      this.s[i] = (z ^ (z >>> 16)) >>> 0;
    }
  }

  /** Uniform 32-bit integer. */
  nextU32(): number {
    const s = this.s;
    const r = Math.imul(rotl(Math.imul(s[1], 5) >>> 0, 7), 9) >>> 0;
    const t = (s[1] << 9) >>> 0;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 11);
    return r;
  }

  /** Uniform in [0, 1). */
  uniform(): number {
    return (this.nextU32() >>> 8) / 16777216;
  }

  normal(): number {
    if (this.spare !== null) {
      const v = this.spare;
      this.spare = null;
      return v;
    }
    let u = 0;
    while (u === 0) u = this.uniform();
    const v = this.uniform();
    const r = Math.sqrt(-2 * Math.log(u));
    this.spare = r * Math.sin(2 * Math.PI * v);
    return r * Math.cos(2 * Math.PI * v);
  }

  /** n normals: the stream of n calls to normal(), drawn a Box-Muller pair at a time. */
  normals(n: number, out = new Float64Array(n)): Float64Array {
    let i = 0;
    if (n > 0 && this.spare !== null) {
      out[i++] = this.spare;
      this.spare = null;
    }
    const TWO_PI = 2 * Math.PI;
    while (i < n) {
      let u = 0;
      while (u === 0) u = (this.nextU32() >>> 8) / 16777216;
      const v = (this.nextU32() >>> 8) / 16777216;
      const r = Math.sqrt(-2 * Math.log(u));
      out[i++] = r * Math.cos(TWO_PI * v);
      const second = r * Math.sin(TWO_PI * v);
      if (i < n) out[i++] = second;
      else this.spare = second;
    }
    return out;
  }
}

function rotl(x: number, k: number): number {
  return ((x << k) | (x >>> (32 - k))) >>> 0;
}

/** A new random seed for the UI's dice button (not for reproducibility). */
export function randomSeed(): number {
  return Math.floor(Math.random() * 2 ** 31);
}
