/**
 * npm run bench:profile [-- --model public/models/<id>.json] [--K 10] [--runs 30] [--outside-only]
 *
 * Where the network's time goes, per operator type, in onnxruntime-web WASM (1 thread)
 * and in onnxruntime-node (native, 1 thread), from onnxruntime's own profiler; and the
 * matrix-product throughput (GFLOP/s) of each. The WASM kernels are SIMD128 (4 float
 * lanes, and this onnxruntime-web build has no relaxed-SIMD fused multiply-add), the
 * native ones AVX-512: the GEMM ratio is the floor of what the browser can reach
 * against a native runtime on this machine.
 *
 * Then the time outside the network: one default prediction (K samples at the manifest's
 * steps, sampler and grid) is run once on onnxruntime-web to record the network's answers,
 * and then replayed many times with a NoiseModel that hands those answers back instantly, so
 * what is timed is the sampler alone (completion, DDIM steps, the x0 clip, transforms), for
 * the app's first example clip and the synthetic observation, with and without the x0 clip.
 * Not a test: numbers depend on the machine.
 */
import { spawnSync } from 'node:child_process';
import { mkdtempSync, readFileSync, readdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { parseManifest, type Manifest } from '../src/manifest';
import { createNoiseModel, type OrtRuntime } from '../src/ort';
import { modelContext, predict } from '../src/predict';
import type { NoiseModel } from '../src/sampler';
import { examplePath, exampleObservation, syntheticObservation } from './common';
import { existsSync } from 'node:fs';

const ROOT = resolve(new URL('.', import.meta.url).pathname, '..');
const args = process.argv.slice(2);
const opt = (k: string, d: string) => { const i = args.indexOf(`--${k}`); return i >= 0 ? args[i + 1] : d; };
const manPath = resolve(opt('model', join(ROOT, 'public', 'models', 'h36m-web.fp16.json')));
const K = Number(opt('K', '10')), RUNS = Number(opt('runs', '30')), WARM = 5;

interface Ev { cat?: string; name: string; dur: number; args?: { op_name?: string; input_type_shape?: Record<string, number[]>[]; output_type_shape?: Record<string, number[]>[] } }
interface Prof { perRunUs: Map<string, number>; gemmUs: number; gemmFlops: number; runUs: number }

const GEMMS = new Set(['MatMul', 'Gemm', 'FusedMatMul', 'MatMulInteger', 'DynamicQuantizeMatMul', 'QLinearMatMul']);
const dims = (s: Record<string, number[]> | undefined) => (s ? Object.values(s)[0] : []);

/** Sum the kernel events of the timed runs (the last RUNS model_run spans) by operator type. */
function summarize(events: Ev[]): Prof {
  const runs = events.filter((e) => e.name === 'model_run');
  const nodes = events.filter((e) => e.cat === 'Node' && e.name.endsWith('_kernel_time'));
  const skip = nodes.length - Math.round((nodes.length * RUNS) / runs.length);   // the warm-up runs' kernels
  const perRunUs = new Map<string, number>();
  let gemmUs = 0, gemmFlops = 0;
  for (const e of nodes.slice(skip)) {
    const op = e.args?.op_name ?? '?';
    perRunUs.set(op, (perRunUs.get(op) ?? 0) + e.dur / RUNS);
    if (GEMMS.has(op)) {
      const a = dims(e.args?.input_type_shape?.[0]), out = dims(e.args?.output_type_shape?.[0]);
      const inner = a[a.length - 1] ?? 0;
      gemmFlops += (2 * inner * out.reduce((p, d) => p * d, 1)) / RUNS;
      gemmUs += e.dur / RUNS;
    }
  }
  const runUs = runs.slice(-RUNS).reduce((s, r) => s + r.dur, 0) / RUNS;
  return { perRunUs, gemmUs, gemmFlops, runUs };
}

function feeds(ort: typeof import('onnxruntime-web'), m: Manifest) {
  const L = m.n_pre, C = m.channels, n = K * L * C;
  const rnd = (len: number) => Float32Array.from({ length: len }, (_, i) => Math.sin(i * 12.9898) * 0.5);
  return {
    x_t: new ort.Tensor('float32', rnd(n), [K, L, C]),
    t: new ort.Tensor('int64', BigInt64Array.from({ length: K }, () => 500n), [K]),
    cond: new ort.Tensor('float32', rnd(n), [K, L, C]),
    cond_mask: new ort.Tensor('float32', new Float32Array(K).fill(1), [K]),
  };
}

async function timeRuns(session: { run(f: object): Promise<unknown> }, f: object) {
  for (let i = 0; i < WARM; i++) await session.run(f);
  for (let i = 0; i < RUNS; i++) await session.run(f);
}

/** In a child process (the WASM build prints its profile straight to stdout): run, print, exit. */
async function webChild(bytes: Uint8Array, m: Manifest): Promise<void> {
  const ort = await import('onnxruntime-web');
  ort.env.wasm.numThreads = 1;
  const s = await ort.InferenceSession.create(bytes, { executionProviders: ['wasm'], enableProfiling: true, logSeverityLevel: 3 });
  await timeRuns(s, feeds(ort, m));
  s.endProfiling();
  await s.release();
}

function profileWeb(): Prof {
  const r = spawnSync(process.execPath, [...process.execArgv, new URL(import.meta.url).pathname, '--child', 'web', ...args],
    { encoding: 'utf8', maxBuffer: 1 << 28 });
  const text = r.stdout ?? '';
  if (r.status !== 0 || !text.includes('[')) throw new Error(`the WASM profile run failed: ${(r.stderr || text).trim().split('\n').slice(-3).join(' | ')}`);
  return summarize(JSON.parse(text.slice(text.indexOf('['), text.lastIndexOf(']') + 1)) as Ev[]);
}

async function profileNode(bytes: Uint8Array, m: Manifest): Promise<Prof> {
  const ort = await import('onnxruntime-node');
  const dir = mkdtempSync(join(tmpdir(), 'ortprof-'));
  try {
    const s = await ort.InferenceSession.create(bytes, {
      executionProviders: ['cpu'], intraOpNumThreads: 1, interOpNumThreads: 1, enableProfiling: true, profileFilePrefix: join(dir, 'p'), logSeverityLevel: 3,
    });
    await timeRuns(s, feeds(ort as unknown as typeof import('onnxruntime-web'), m));
    s.endProfiling();
    await s.release();
    const file = readdirSync(dir).find((f) => f.endsWith('.json'));
    if (!file) throw new Error('onnxruntime-node wrote no profile');
    return summarize(JSON.parse(readFileSync(join(dir, file), 'utf8')) as Ev[]);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
}

/** The sampler's own time per default prediction (the network replayed), median of `reps`. */
async function outside(bytes: Uint8Array, m: Manifest): Promise<void> {
  const ort = (await import('onnxruntime-web')) as unknown as OrtRuntime;
  const net = await createNoiseModel(ort, bytes, m, { backend: 'wasm', executionProviders: ['wasm'], threads: 1, reason: 'profile' });
  const ctx = modelContext(m);
  const cfg = { samples: K, steps: m.default_steps, sampler: m.default_sampler, grid: m.default_grid ?? 'uniform', mode: 'predict' as const, seed: 1 };
  const ex = resolve(dirname(manPath), '..', examplePath(m));
  const obs: [string, Float64Array][] = [['synthetic', syntheticObservation(m)]];
  if (existsSync(ex)) obs.unshift(['example', exampleObservation(m, readFileSync(ex, 'utf8'))]);
  console.log(`\ntime outside the network: one prediction of K=${K} at the defaults (${cfg.steps} ${cfg.sampler} steps, ${cfg.grid} grid), the network's answers replayed; median of ${RUNS} runs, ms (network time: one call's median on ORT-web WASM, 1 thread)`);
  for (const [name, observed] of obs) {
    const answers: Float32Array[] = [];
    let callMs: number[] = [];
    const rec: NoiseModel = { async eps(x, t, c, cm, B) { const t0 = performance.now(); const e = await net.eps(x, t, c, cm, B); callMs.push(performance.now() - t0); answers.push(e.slice()); return e; } };
    await predict(rec, ctx, { ...cfg, windows: [{ observed }] });
    callMs = []; answers.length = 0;
    await predict(rec, ctx, { ...cfg, windows: [{ observed }] });
    callMs.sort((a, b) => a - b);
    const call = callMs[callMs.length >> 1];
    let n = 0;
    const replay: NoiseModel = { async eps() { return answers[n++ % answers.length].slice(); } };
    const row: string[] = [];
    for (const clip of [true, false]) {
      const ts: number[] = [];
      for (let r = 0; r < RUNS; r++) {
        n = 0;
        const t0 = performance.now();
        await predict(replay, ctx, { ...cfg, windows: [{ observed }], x0Clip: clip });
        ts.push(performance.now() - t0);
      }
      ts.sort((a, b) => a - b);
      const med = ts[ts.length >> 1];
      row.push(`x0 clip ${clip ? 'on ' : 'off'} ${med.toFixed(2).padStart(7)} ms (${((100 * med) / (med + cfg.steps * call)).toFixed(1)}% of a prediction with the network at ${call.toFixed(1)} ms a call)`);
    }
    console.log(`${name.padEnd(10)} ${row.join('; ')}`);
  }
  await net.release();
}

async function main() {
  const m = parseManifest(JSON.parse(readFileSync(manPath, 'utf8')), manPath);
  const bytes = new Uint8Array(readFileSync(join(dirname(manPath), m.onnx)));
  if (args.includes('--child')) return webChild(bytes, m);
  if (args.includes('--outside-only')) return outside(bytes, m);
  const web = profileWeb();
  const nat = await profileNode(bytes, m);
  const ops = [...new Set([...web.perRunUs.keys(), ...nat.perRunUs.keys()])].sort((a, b) => (web.perRunUs.get(b) ?? 0) - (web.perRunUs.get(a) ?? 0));
  const tot = (p: Prof) => [...p.perRunUs.values()].reduce((s, v) => s + v, 0);
  const cell = (p: Prof, op: string) => { const v = p.perRunUs.get(op) ?? 0; return `${(v / 1000).toFixed(2)} ms (${((100 * v) / tot(p)).toFixed(1)}%)`; };
  console.log(`\n${m.onnx}: one network call, B=${K}, 1 thread, mean of ${RUNS} runs (onnxruntime profiler)`);
  console.log(`${'operator'.padEnd(22)}${'ORT-web WASM'.padStart(22)}${'ORT-node native'.padStart(22)}`);
  for (const op of ops) console.log(`${op.padEnd(22)}${cell(web, op).padStart(22)}${cell(nat, op).padStart(22)}`);
  console.log(`${'whole call'.padEnd(22)}${`${(web.runUs / 1000).toFixed(2)} ms`.padStart(22)}${`${(nat.runUs / 1000).toFixed(2)} ms`.padStart(22)}`);
  const gf = (p: Prof) => p.gemmFlops / (p.gemmUs * 1e3);
  console.log(`matrix products: ${(web.gemmFlops / 1e9).toFixed(3)} GFLOP per call; WASM ${gf(web).toFixed(1)} GFLOP/s, native ${gf(nat).toFixed(1)} GFLOP/s (native ${(gf(nat) / gf(web)).toFixed(2)}x faster)`);
  await outside(bytes, m);
}
main().catch((e) => { console.error(`error: ${e instanceof Error ? e.message : e}`); process.exit(1); });
