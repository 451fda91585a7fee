/**
 * Orthonormal DCT-II over time, keeping the first L coefficients:
 * D[k, i] = w_k cos(pi (i + 1/2) k / N), w_0 = sqrt(1/N), w_k = sqrt(2/N).
 * Motions are row-major [N][C], spectra [L][C].
 */

export interface Dct {
  N: number;
  L: number;
  /** D[:L], row-major [L][N]. */
  fwd: Float64Array;
  /** D^-1[:, :L] = D[:L]^T, row-major [N][L]. */
  inv: Float64Array;
}

export function dctMatrix(N: number): Float64Array {
  const D = new Float64Array(N * N);
  for (let k = 0; k < N; k++) {
    const w = k === 0 ? Math.sqrt(1 / N) : Math.sqrt(2 / N);
    for (let i = 0; i < N; i++) D[k * N + i] = w * Math.cos((Math.PI * (i + 0.5) * k) / N);
  }
  return D;
}

export function makeDct(N: number, L: number): Dct {
  if (!(Number.isInteger(N) && Number.isInteger(L) && L >= 1 && L <= N)) throw new Error(`bad DCT size N=${N} L=${L}`);
  const D = dctMatrix(N);
  const fwd = D.slice(0, L * N);
  const inv = new Float64Array(N * L);
  for (let i = 0; i < N; i++) for (let k = 0; k < L; k++) inv[i * L + k] = D[k * N + i];
  return { N, L, fwd, inv };
}

/** out[L][C] = D[:L] @ x[N][C] for `batch` motions laid out one after another. */
export function dctForward(d: Dct, x: ArrayLike<number>, C: number, batch = 1, out = new Float64Array(batch * d.L * C)): Float64Array {
  const { N, L, fwd } = d;
  for (let b = 0; b < batch; b++) {
    const xo = b * N * C, yo = b * L * C;
    for (let k = 0; k < L; k++) {
      const row = yo + k * C;
      for (let c = 0; c < C; c++) out[row + c] = 0;
      for (let i = 0; i < N; i++) {
        const w = fwd[k * N + i];
        const xi = xo + i * C;
        for (let c = 0; c < C; c++) out[row + c] += w * x[xi + c];
      }
    }
  }
  return out;
}

/** out[N][C] = D^-1[:, :L] @ y[L][C] for `batch` spectra. */
export function dctInverse(d: Dct, y: ArrayLike<number>, C: number, batch = 1, out = new Float64Array(batch * d.N * C)): Float64Array {
  const { N, L, inv } = d;
  for (let b = 0; b < batch; b++) {
    const xo = b * N * C, yo = b * L * C;
    for (let i = 0; i < N; i++) {
      const row = xo + i * C;
      for (let c = 0; c < C; c++) out[row + c] = 0;
      for (let k = 0; k < L; k++) {
        const w = inv[i * L + k];
        const yk = yo + k * C;
        for (let c = 0; c < C; c++) out[row + c] += w * y[yk + c];
      }
    }
  }
  return out;
}
