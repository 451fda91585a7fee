/** The cosine noise schedule (Nichol & Dhariwal 2021) and DDIM time grids, as data. */

/** alpha_bar indexed 0..T-1, computed as the reference does (float64). */
export function cosineAlphaBar(T = 1000, s = 0.008): Float64Array {
  const f = (x: number) => Math.cos((((x / T) + s) / (1 + s)) * Math.PI * 0.5) ** 2;
  const ab0 = f(0);
  const out = new Float64Array(T);
  let prod = 1;
  let prev = 1; // ab(0) / ab(0)
  for (let i = 1; i <= T; i++) {
    const cur = f(i) / ab0;
    const beta = Math.min(Math.max(1 - cur / prev, 0), 0.999);
    prod *= 1 - beta;
    out[i - 1] = prod;
    prev = cur;
  }
  return out;
}

export interface TimeGrid {
  /** Timesteps in increasing order, e.g. [1, 11, ..., 991]. */
  t: number[];
  /** Previous timesteps, e.g. [0, 1, 11, ..., 981]. */
  prev: number[];
}

export function ddimTimesteps(steps: number, T = 1000): TimeGrid {
  // steps = T would need alpha_bar[T], which does not exist (the grid starts at t = 1)
  if (!Number.isInteger(steps) || steps <= 0 || steps >= T || T % steps !== 0) throw new RangeError(`steps must be a divisor of ${T} below ${T}, got ${steps}`);
  const c = T / steps;
  const t: number[] = [];
  for (let i = 0; i < T; i += c) t.push(i + 1);
  return { t, prev: [0, ...t.slice(0, -1)] };
}

/** Step counts that divide T, for the UI. */
export function validStepCounts(T = 1000): number[] {
  const out: number[] = [];
  for (let s = 1; s < T; s++) if (T % s === 0) out.push(s);
  return out;
}
