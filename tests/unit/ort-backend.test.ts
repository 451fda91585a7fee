/** src/ort.ts owns onnxruntime: runtime settings, feature detection, the WebGPU -> WebAssembly fallback; the warm-up (src/predict.ts). */
import { describe, expect, it } from 'vitest';
import * as ort from 'onnxruntime-web';
import { configureWebRuntime, identityModel, openNoiseModel, type OrtRuntime, probeEnvironment, startRuntime } from '../../src/ort';
import { WARM_UP_CALLS, modelContext, warmUpPrediction } from '../../src/predict';
import { timeGrid } from '../../src/schedule';
import type { NoiseModel } from '../../src/sampler';
import { tinyBytes, tinyManifest } from './fixtures';

const env = { wantWebGPU: true, hasWebGPU: true, hasAdapter: true, crossOriginIsolated: false, hardwareConcurrency: 4 };

/** onnxruntime-web whose sessions fail on WebGPU, recording the providers each session asked for. */
function failingGpu(asked: string[][]): OrtRuntime {
  return {
    Tensor: ort.Tensor,
    InferenceSession: {
      create(bytes, options) {
        const eps = (options?.executionProviders ?? []) as string[];
        asked.push(eps);
        if (eps.includes('webgpu')) return Promise.reject(new Error('no WebGPU device here'));
        return ort.InferenceSession.create(bytes, options);
      },
    },
  };
}

describe('onnxruntime ownership (src/ort.ts)', () => {
  it('starts the runtime ahead of any model: one identity session with the chosen threads, run and released', async () => {
    expect(Array.from(identityModel().slice(0, 2))).toEqual([8, 8]); // ir_version 8, a protobuf field 1 varint
    const made: { threads?: number; released: boolean }[] = [];
    const rt: OrtRuntime = {
      Tensor: ort.Tensor,
      env: { wasm: {} },
      InferenceSession: {
        async create(bytes, options) {
          const s = await ort.InferenceSession.create(bytes, options);
          const rec = { threads: rt.env!.wasm!.numThreads, released: false };
          made.push(rec);
          return Object.assign(Object.create(s), { run: s.run.bind(s), release: async () => { rec.released = true; await s.release(); } });
        },
      },
    };
    const y = await startRuntime(rt, { backend: 'wasm', executionProviders: ['wasm'], threads: 1, reason: 'test' });
    expect(y).toBe(1.5);
    expect(made).toEqual([{ threads: 1, released: true }]);
    // a runtime that cannot start says so to the caller (the worker then lets the load report it)
    const broken: OrtRuntime = { Tensor: ort.Tensor, InferenceSession: { create: () => Promise.reject(new Error('no SIMD')) } };
    await expect(startRuntime(broken, { backend: 'wasm', executionProviders: ['wasm'], threads: 1, reason: 'test' })).rejects.toThrow('no SIMD');
  });
  it('configures the web runtime: wasm paths, no proxy, errors only', () => {
    const rt = { ...failingGpu([]), env: { logLevel: 'warning', wasm: { proxy: true } as { proxy?: boolean; wasmPaths?: unknown } } };
    configureWebRuntime(rt, '/ort/');
    expect(rt.env).toEqual({ logLevel: 'error', wasm: { proxy: false, wasmPaths: '/ort/' } });
  });
  it('probes WebGPU: the adapter is asked only when WebGPU is wanted, a throwing adapter counts as none', async () => {
    let asked = 0;
    const gpu = { requestAdapter: async () => { asked++; return {}; } };
    expect(await probeEnvironment({ gpu, hardwareConcurrency: 8 }, false, true)).toEqual({ wantWebGPU: false, hasWebGPU: true, hasAdapter: undefined, crossOriginIsolated: true, hardwareConcurrency: 8 });
    expect(asked).toBe(0);
    expect((await probeEnvironment({ gpu, hardwareConcurrency: 8 }, true, false, 2)).hasAdapter).toBe(true);
    expect(asked).toBe(1);
    const broken = { requestAdapter: async () => { throw new Error('blocked'); } };
    expect((await probeEnvironment({ gpu: broken, hardwareConcurrency: 2 }, true, false)).hasAdapter).toBe(false);
    expect((await probeEnvironment({ hardwareConcurrency: 2 }, true, false)).hasWebGPU).toBe(false);
  });
  it('falls back to WebAssembly when a WebGPU session fails to start, and says why', async () => {
    const asked: string[][] = [];
    const m = await openNoiseModel(failingGpu(asked), tinyBytes(), tinyManifest(), env);
    expect(asked).toEqual([['webgpu', 'wasm'], ['wasm']]);
    expect(m.backend.backend).toBe('wasm');
    expect(m.backend.reason).toMatch(/^WebGPU failed to start \(.*no WebGPU device here.*\); using WebAssembly/);
    await m.release();
  });
  it('does not hide a failure on WebAssembly', async () => {
    await expect(openNoiseModel(failingGpu([]), new Uint8Array(10), tinyManifest(), { ...env, wantWebGPU: false })).rejects.toThrow(/could not be loaded/);
    await expect(openNoiseModel(failingGpu([]), new Uint8Array(10), tinyManifest(), env, { verify: true })).rejects.toThrow(/bytes, the manifest says/);
  });
  it('warms up with a whole default prediction at the batch the app will ask for', async () => {
    const calls: { B: number; t: number }[] = [];
    const model: NoiseModel = { async eps(x, t, _c, _m, B) { calls.push({ B, t: t[0] }); return new Float32Array(x.length); } };
    const man = tinyManifest();
    const ctx = modelContext(man);
    await warmUpPrediction(model, ctx, 3);
    const grid = timeGrid(man.default_steps, ctx.alphaBar, man.default_grid ?? 'uniform');
    expect(calls).toEqual(Array.from(grid.t).reverse().map((t) => ({ B: 3, t })));
    calls.length = 0;
    // at least one sample; whole predictions repeat until they have made minCalls network calls
    const S = man.default_steps;
    expect(await warmUpPrediction(model, ctx, 0, { minCalls: S + 1 })).toBe(2 * S);
    expect(calls.length).toBe(2 * S);
    expect(calls.every((c) => c.B === 1)).toBe(true);
  });
  it('warms up for at least WARM_UP_CALLS network calls, whatever the default steps', async () => {
    for (const steps of [1, 2, 5, 8, 10]) {          // divisors of the fixture's 1000 noise steps (its uniform grid)
      let n = 0;
      const model: NoiseModel = { async eps(x) { n++; return new Float32Array(x.length); } };
      const man = { ...tinyManifest(), default_steps: steps };
      expect(await warmUpPrediction(model, modelContext(man), 2)).toBe(n);
      expect(n).toBe(Math.ceil(WARM_UP_CALLS / steps) * steps);
    }
  });
  it('ends the warm-up after the network call under way when its signal aborts', async () => {
    const stop = new AbortController();
    let n = 0;
    const model: NoiseModel = {
      async eps(x) {
        if (++n === 3) stop.abort();                       // a prediction asked for during the third call
        return new Float32Array(x.length);
      },
    };
    const man = { ...tinyManifest(), default_steps: 2 };
    expect(await warmUpPrediction(model, modelContext(man), 2, { minCalls: 20, signal: stop.signal })).toBe(3);
    expect(n).toBe(3);
    stop.abort();
    expect(await warmUpPrediction(model, modelContext(man), 2, { signal: stop.signal })).toBe(0);   // aborted before it starts
    // the worker's case: onStep yields after each call, and a request handled there aborts the rest
    const later = new AbortController();
    let seen = 0;
    const quiet: NoiseModel = { async eps(x) { return new Float32Array(x.length); } };
    const got = await warmUpPrediction(quiet, modelContext(man), 2, {
      minCalls: 20, signal: later.signal, onStep: async () => { if (++seen === 5) later.abort(); },
    });
    expect([got, seen]).toEqual([5, 5]);
  });
});
