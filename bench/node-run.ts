/** One Node runtime of `npm run bench` (separate process: ORT-web's thread count is fixed at first use). */
import { existsSync, readFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { parseManifest } from '../src/manifest';
import { createNoiseModel, type OrtRuntime, type BackendChoice } from '../src/ort';
import { examplePath, exampleObservation, selectConfigs, syntheticObservation, timePrediction } from './common';

async function main() {
  const [runtime, threadsArg, manPath, only, obsKind = 'example'] = process.argv.slice(2);
  const threads = Number(threadsArg);
  const man = parseManifest(JSON.parse(readFileSync(manPath, 'utf8')), manPath);
  const bytes = new Uint8Array(readFileSync(join(dirname(manPath), man.onnx)));
  const ex = resolve(dirname(manPath), '..', examplePath(man));
  const observation = obsKind === 'example' && existsSync(ex) ? exampleObservation(man, readFileSync(ex, 'utf8')) : syntheticObservation(man);
  const ort = (runtime === 'node' ? await import('onnxruntime-node') : await import('onnxruntime-web')) as unknown as OrtRuntime;
  const choice: BackendChoice = runtime === 'node'
    ? { backend: 'cpu', executionProviders: ['cpu'], threads, reason: 'bench' }
    : { backend: 'wasm', executionProviders: ['wasm'], threads, reason: 'bench' };
  const model = await createNoiseModel(ort, bytes, man, choice);
  const name = runtime === 'node' ? `node-ort-node-${threads}t` : `node-ort-web-wasm-${threads}t`;
  for (const c of selectConfigs(only)) {
    console.log(JSON.stringify(await timePrediction(name, model, man, c, 5, observation)));
  }
  await model.release();
}
main().catch((e) => { console.error(`error: ${e instanceof Error ? e.message : e}`); process.exit(1); });
