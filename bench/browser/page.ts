/** Browser half of `npm run bench`: onnxruntime-web WASM in headless Chromium. Results land in window.__bench. */
import { parseManifest } from '../../src/manifest';
import { createNoiseModel } from '../../src/ort';
import { examplePath, exampleObservation, selectConfigs, syntheticObservation, timePrediction, type BenchRow } from '../common';

declare global { interface Window { __bench?: { rows: BenchRow[]; error?: string; done: boolean; isolated: boolean } } }

async function main() {
  const q = new URLSearchParams(location.search);
  const id = q.get('model') ?? 'h36m-web';
  const threadsList = (q.get('threads') ?? '1,2').split(',').map(Number);
  const only = q.get('configs');
  const state = { rows: [] as BenchRow[], done: false, isolated: self.crossOriginIsolated };
  window.__bench = state;
  // ORT is loaded as the file it ships as (not through Vite), so its pthread workers and .wasm resolve next to it.
  const ort = (await import(/* @vite-ignore */ `${location.origin}/ort/ort.wasm.min.mjs`)) as typeof import('onnxruntime-web');
  ort.env.wasm.wasmPaths = '/ort/';
  const man = parseManifest(await (await fetch(`/models/${id}.json`)).json());
  const bytes = new Uint8Array(await (await fetch(`/models/${man.onnx}`)).arrayBuffer());
  const ex = q.get('observation') === 'synthetic' ? null : await fetch(`/${examplePath(man)}`);
  // a model without examples (a new student): the dev server answers its index page, so the synthetic one, as in Node
  const isJson = ex?.ok && (ex.headers.get('content-type') ?? '').includes('json');
  const observation = isJson ? exampleObservation(man, await ex.text()) : syntheticObservation(man);
  for (const threads of threadsList) {
    const model = await createNoiseModel(ort, bytes, man, { backend: 'wasm', executionProviders: ['wasm'], threads, reason: 'bench' });
    for (const c of selectConfigs(only)) {
      state.rows.push(await timePrediction(`chromium-wasm-${threads}t`, model, man, c, 5, observation));
      (document.getElementById('out') as HTMLElement).textContent = JSON.stringify(state.rows, null, 1);
    }
    await model.release();
  }
  state.done = true;
}
main().catch((e) => { window.__bench = { rows: [], error: String(e), done: true, isolated: self.crossOriginIsolated }; });
