/**
 * npx tsx bench/control-span.ts [--model public/models/<id>.json] [--clip public/examples/<id>/<clip>.json]
 *
 * What part control holds, in the app's pipeline (src/predict.ts, onnxruntime-node, 1 thread): for three
 * windows of the clip, sample 3 of a 6-sample prediction (rigid at the end, as the app makes it) is the
 * reference, and right leg and left arm are held to it. Printed per window, mean per joint over the
 * predicted frames: the held joints' distance to the reference in predict()'s samples (holdParts: 0);
 * what the DCT-completion alone would leave of them, the known motion (observation spliced before the
 * reference) cut to the DCT's first L coefficients; the reference alone cut so. The completion at the
 * last step adds its noise to that (sqrt(1 - ab_0) per coefficient, 0.41 cm per joint on H36M).
 * Not a test: numbers depend on the model and the clip.
 */
import { readFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { parseManifest } from '../src/manifest';
import { createNoiseModel, type OrtRuntime } from '../src/ort';
import { toModelSpace } from '../src/pose';
import { modelContext, predict } from '../src/predict';
import { parseMotionJson, resampleClip } from '../src/motion-json';
import { dctForward, dctInverse } from '../src/dct';

const arg = (name: string, def: string) => (process.argv.includes(name) ? process.argv[process.argv.indexOf(name) + 1] : def);
const manPath = arg('--model', 'public/models/h36m-web.fp16.json');
const clipPath = arg('--clip', 'public/examples/h36m-web/cmu-102_31.json');
const manifest = parseManifest(JSON.parse(readFileSync(manPath, 'utf8')), manPath);
const ctx = modelContext(manifest);
const { H, N, C, J } = ctx;
const clip = resampleClip(parseMotionJson(readFileSync(clipPath, 'utf8'), manifest.joints, clipPath), manifest.fps);
const ort = (await import('onnxruntime-node')) as unknown as OrtRuntime;
const bytes = new Uint8Array(readFileSync(join(dirname(manPath), manifest.onnx)));
const model = await createNoiseModel(ort, bytes, manifest, { backend: 'cpu', executionProviders: ['cpu'], threads: 1, reason: 'bench' });
const base = { steps: manifest.default_steps, sampler: manifest.default_sampler, grid: manifest.default_grid ?? 'uniform' } as const;
const parts = ['right_leg', 'left_arm'];
const held = parts.flatMap((p) => manifest.groups![p]);
/** Mean distance per held joint over frames H..N between motion rows a (at ao) and b (at bo), metres. */
const heldDistance = (a: ArrayLike<number>, b: ArrayLike<number>, ao = 0, bo = 0) => {
  let s = 0;
  for (let f = H; f < N; f++) for (const j of held) {
    const i = f * C + 3 * j;
    s += Math.hypot(a[ao + i] - b[bo + i], a[ao + i + 1] - b[bo + i + 1], a[ao + i + 2] - b[bo + i + 2]);
  }
  return s / ((N - H) * held.length);
};
const cm = (m: number) => `${(100 * m).toFixed(3)} cm`;
console.log(`${manPath} (${base.steps} ${base.sampler} steps, ${base.grid} grid), ${clipPath}: ${parts.join(' + ')} held to sample 3`);
for (const start of [0, 20, 40]) {
  if (start + H > clip.frames) break;
  const observed = toModelSpace(clip.data, H, J, start);
  const p = await predict(model, ctx, { ...base, seed: 0, windows: [{ observed }], mode: 'predict', samples: 6, rigid: 'end' });
  const ref = p.motion.slice(2 * N * C, 3 * N * C);
  const spliced = ref.slice();
  spliced.set(observed.subarray(0, H * C), 0);
  const cut = (m: Float64Array) => dctInverse(ctx.dct, dctForward(ctx.dct, m, C), C);
  const c = await predict(model, ctx, { ...base, seed: 1, windows: [{ observed, reference: ref }], mode: 'control', parts, samples: 6, rigid: 'end' });
  let got = 0;
  for (let k = 0; k < 6; k++) got += heldDistance(c.motion, ref, k * N * C) / 6;
  console.log(`  start ${start}: held joints ${cm(got)} from the reference; the completion's span alone: ${cm(heldDistance(cut(spliced), ref))} (the reference alone: ${cm(heldDistance(cut(ref), ref))})`);
}
await model.release();
