/** Loads the fixtures written by `python -m export.fixtures`. */
import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { parseManifest, type Manifest } from '../../src/manifest';

export const FIXTURES = join(__dirname, '..', 'fixtures');

export interface Trace {
  sampler: 'ddim' | 'dpmpp';
  mode: 'predict' | 'switch' | 'control';
  steps: number;
  samples: number;
  parts: string[];
  timesteps: number[];
  late_t: number;
  grid: 'uniform' | 'quadratic' | 'linear' | 'signal';
  /** Pose-space x0 clipping margin of the trace, if it clips. */
  x0_clip?: number;
  rigid?: import('../../src/rigid').RigidMode;
  arrays: Record<string, { data: Float32Array; shape: number[] }>;
}

export function loadTrace(name: string): Trace {
  const meta = JSON.parse(readFileSync(join(FIXTURES, 'traces', `${name}.json`), 'utf8'));
  const buf = readFileSync(join(FIXTURES, 'traces', `${name}.bin`));
  const all = new Float32Array(buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength));
  const arrays: Trace['arrays'] = {};
  for (const [k, v] of Object.entries(meta.arrays as Record<string, { shape: number[]; offset: number }>)) {
    const n = v.shape.reduce((a, b) => a * b, 1);
    arrays[k] = { data: all.subarray(v.offset, v.offset + n), shape: v.shape };
  }
  return { ...meta, arrays };
}

export function tinyManifest(): Manifest {
  return parseManifest(JSON.parse(readFileSync(join(FIXTURES, 'tiny.json'), 'utf8')), 'tiny.json');
}

export function tinyBytes(): Uint8Array {
  return new Uint8Array(readFileSync(join(FIXTURES, 'tiny.onnx')));
}

export function maxAbsDiff(a: ArrayLike<number>, b: ArrayLike<number>): number {
  if (a.length !== b.length) throw new Error(`length ${a.length} != ${b.length}`);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
}
