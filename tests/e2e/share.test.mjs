/**
 * Share links, exports and the teaching view, in a real Chromium against the
 * production build: a link made in one browser opens the same samples in a
 * fresh one without running the model; Re-sample reproduces them; broken,
 * foreign and newer links give a message and a working app; the JSON and BVH
 * downloads hold the samples on screen; the teaching view steps through one
 * traced sampling in every mode.
 *
 * The codec itself (src/share/codec.ts) is loaded through tsx only to forge
 * links the app cannot make (another model, another build, a newer format).
 */
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { after, before, test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { tsImport } from 'tsx/esm/api';
import { SHOTS, byTest, launch, openReadyApp, setField, waitStatus } from './lib.mjs';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const codec = await tsImport(join(ROOT, 'src/share/codec.ts'), import.meta.url);
const bytesLib = await tsImport(join(ROOT, 'src/share/bytes.ts'), import.meta.url);
const INDEX = JSON.parse(readFileSync(join(ROOT, 'public/models/index.json'), 'utf8'));
const DEFAULT = INDEX.models.find((m) => m.default) ?? INDEX.models[0];
const MANIFEST = JSON.parse(readFileSync(join(ROOT, 'public/models', DEFAULT.manifest), 'utf8'));
const GRID = MANIFEST.default_grid ?? 'uniform'; // the links below are made with the default grid

const STEPS = 20;
let app, page; // the browser that makes the links
let fresh; // a second browser profile that opens them
const made = {}; // what the first browser showed when it made the K=10 link

before(async () => {
  app = await openReadyApp();
  page = app.page;
});
after(async () => {
  await app?.close();
  await fresh?.close();
});

async function predict(p = page, timeout = 300_000) {
  await p.click(byTest('predict'));
  const s = await waitStatus(p, ['done', 'error'], timeout);
  assert.equal(s, 'done', await p.locator(byTest('predict-error')).textContent());
}

async function share(p = page) {
  await p.click(byTest('share'));
  await p.waitForFunction(() => document.querySelector('[data-testid="share-url"]').value.length > 0 || !document.querySelector('[data-testid="share-encode-error"]').hidden, null, { timeout: 30_000 });
  const r = await p.evaluate(() => ({
    url: document.querySelector('[data-testid="share-url"]').value,
    readOnly: document.querySelector('[data-testid="share-url"]').readOnly,
    size: document.querySelector('[data-testid="share-size"]').textContent,
    bytes: Number(document.querySelector('[data-testid="share-size"]').dataset.bytes),
    error: document.querySelector('[data-testid="share-encode-error"]').hidden ? null : document.querySelector('[data-testid="share-encode-error"]').textContent,
  }));
  assert.equal(r.error, null);
  assert.ok(r.readOnly, 'the share field is read-only');
  assert.equal(r.bytes, Buffer.byteLength(r.url), 'the shown size is the link size in bytes');
  return r;
}

/** Largest 3D distance (m) between two lists of samples [K][N*J*3]. */
function maxJointDistance(a, b) {
  assert.equal(a.length, b.length, 'same number of samples');
  let worst = 0;
  for (let k = 0; k < a.length; k++) {
    assert.equal(a[k].length, b[k].length);
    for (let i = 0; i < a[k].length; i += 3) worst = Math.max(worst, Math.hypot(a[k][i] - b[k][i], a[k][i + 1] - b[k][i + 1], a[k][i + 2] - b[k][i + 2]));
  }
  return worst;
}

const samplesOf = (p) => p.evaluate(() => window.__humanmac.samples.map((s) => Array.from(s)));

test('share: links for K=1 and K=10, sizes', async () => {
  await setField(page, 'steps', STEPS);
  await setField(page, 'samples', 1);
  await predict();
  const one = await share();
  console.log(`  share link, K=1 (${STEPS} steps, predict): ${one.url.length} characters (${one.bytes} bytes, payload ${codec.payloadFromUrl(one.url).length}); "${one.size}"`);
  await setField(page, 'samples', 10);
  await predict();
  const ten = await share();
  const payload = codec.payloadFromUrl(ten.url);
  console.log(`  share link, K=10: ${ten.url.length} characters (${ten.bytes} bytes, payload ${payload.length}); "${ten.size}"`);
  // rigid samples (the default) are stored finer (src/share/codec.ts): 16 KB without, 20 KB with
  assert.ok(ten.bytes <= 20 * 1024, `a K=10 link is ${ten.bytes} bytes (limit 20 KB)`);
  assert.ok(one.bytes < ten.bytes);
  assert.match(ten.url, /#s=[A-Za-z0-9_-]+$/);
  // the link decodes (outside the app too) to the model, settings and samples shown
  const view = codec.decodeShare(payload, MANIFEST);
  assert.equal(view.samples, 10);
  assert.equal(view.steps, STEPS);
  assert.equal(view.mode, 'predict');
  assert.equal(view.grid ?? 'uniform', GRID, 'the link carries the grid it was sampled on');
  Object.assign(made, {
    url: ten.url,
    samples: await samplesOf(page),
    prediction: await page.evaluate(() => window.__humanmac.lastPrediction),
    observation: await page.evaluate(() => Array.from(window.__humanmac.observation)),
  });
  // a new prediction makes the old link stale: the field is emptied
  await setField(page, 'samples', 2);
  await predict();
  assert.equal(await page.locator(byTest('share-url')).inputValue(), '');
  assert.equal(await page.locator(byTest('share-box')).isHidden(), true);
});

test('share: the link opens the same samples in a new browser, without running the model', async () => {
  assert.ok(made.url, 'made by the previous test');
  fresh = await launch();
  const p = fresh.page;
  const t0 = Date.now();
  await p.goto(made.url);
  assert.equal(await waitStatus(p, ['done', 'error']), 'done');
  const r = await p.evaluate(() => {
    const h = window.__humanmac;
    return {
      origin: h.origin, marks: h.marks, last: h.lastPrediction, obs: Array.from(h.observation), shared: h.share.shared, linkError: h.errors.link,
      mode: document.querySelector('[data-testid="mode"]').value, grid: document.querySelector('[data-testid="grid"]').value, steps: document.querySelector('[data-testid="steps"]').value,
      info: document.querySelector('[data-testid="shared-info"]').textContent,
    };
  });
  const got = await samplesOf(p);
  const err = maxJointDistance(got, made.samples);
  let obsErr = 0;
  for (let i = 0; i < r.obs.length; i++) obsErr = Math.max(obsErr, Math.abs(r.obs[i] - made.observation[i]));
  console.log(`  opened in a fresh profile in ${((Date.now() - t0) / 1000).toFixed(2)} s: ${got.length} samples, largest joint error ${(err * 1000).toFixed(3)} mm; observation within ${(obsErr * 1000).toFixed(3)} mm; model runs: ${Number.isNaN(r.marks.firstPrediction) ? 'none' : 'some'}`);
  assert.equal(r.origin, 'link');
  assert.ok(Number.isNaN(r.marks.firstPrediction), 'the samples were decoded, not predicted');
  assert.equal(r.linkError, null);
  assert.ok(err < 1e-3, `samples differ by ${(err * 1000).toFixed(3)} mm`);
  assert.ok(obsErr < 1e-4);
  for (const k of ['mode', 'K', 'steps', 'sampler', 'grid', 'seed']) assert.equal(r.last[k], made.prediction[k], k);
  assert.equal(r.mode, 'predict');
  assert.match(r.info, /10 samples/);
  // the grid it was sampled on comes back, in the settings and in the text
  assert.equal(made.prediction.grid, GRID);
  assert.equal(r.shared.grid, GRID);
  assert.equal(r.grid, GRID);
  assert.equal(r.steps, String(STEPS));
  if (GRID !== 'uniform') assert.match(r.info, new RegExp(`${STEPS} [A-Z+]+ steps, ${GRID} grid, seed`));
  assert.deepEqual(fresh.errors, []);
  await p.screenshot({ path: join(SHOTS, 'shared-view.png') });
});

test('share: Re-sample reruns the model with the link\'s seed, steps and sampler', async () => {
  const p = fresh.page;
  const linked = await samplesOf(p);
  await p.click(byTest('resample'));
  assert.equal(await waitStatus(p, ['done', 'error'], 300_000), 'done');
  const r = await p.evaluate(() => ({ origin: window.__humanmac.origin, last: window.__humanmac.lastPrediction }));
  const again = await samplesOf(p);
  const vsLink = maxJointDistance(again, linked);
  const vsOriginal = maxJointDistance(again, made.samples);
  console.log(`  re-sample (${r.last.K} x ${r.last.steps} ${r.last.sampler}, seed ${r.last.seed}): ${(vsLink * 1000).toFixed(3)} mm from the link's samples, ${(vsOriginal * 1000).toFixed(4)} mm from the originals`);
  assert.equal(r.origin, 'model');
  for (const k of ['mode', 'K', 'steps', 'sampler', 'grid', 'seed']) assert.equal(r.last[k], made.prediction[k], k);
  assert.ok(vsLink < 1e-3, `re-sampled ${(vsLink * 1000).toFixed(3)} mm from the link's samples`);
  assert.ok(vsOriginal < 1e-3);
});

/** A payload with its format byte set to v (envelope checksums made right again). */
function withVersion(payload, v) {
  const { bytes } = bytesLib.fromBase64Url(payload);
  bytes[0] = v;
  codec.sealEnvelope(bytes);
  return bytesLib.toBase64Url(bytes);
}

/** A payload whose sampler byte has `grid` in its high nibble (no such grid for 15). */
function withGridIndex(payload, grid) {
  const { bytes } = bytesLib.fromBase64Url(payload);
  const at = 10 + bytes[9] + 32 + 1; // after the model id, its sha256 and the mode byte
  bytes[at] = (bytes[at] & 15) | (grid << 4);
  codec.sealEnvelope(bytes);
  return bytesLib.toBase64Url(bytes);
}

/** A payload naming another model id (any bytes: the app must show it as text, whatever the codec lets through). */
function withModelId(payload, id) {
  const { bytes } = bytesLib.fromBase64Url(payload);
  const n = bytes[9];
  const idb = Buffer.from(id, 'latin1');
  const out = new Uint8Array(bytes.length - n + idb.length);
  out.set(bytes.subarray(0, 9));
  out[9] = idb.length;
  out.set(idb, 10);
  out.set(bytes.subarray(10 + n), 10 + idb.length);
  codec.sealEnvelope(out);
  return bytesLib.toBase64Url(out);
}

test('share: broken, foreign and newer links show a message; the app stays usable', async () => {
  const p = fresh.page;
  const payload = codec.payloadFromUrl(made.url);
  const view = codec.decodeShare(payload, MANIFEST);
  const mid = Math.floor(payload.length / 2);
  const swap = payload[mid] === 'A' ? 'B' : 'A';
  const base = made.url.slice(0, made.url.indexOf('#'));
  const other = { ...MANIFEST, id: 'other-model' };
  const build = { ...MANIFEST, sha256: 'f'.repeat(64) };
  const cases = [
    ['tampered', payload.slice(0, mid) + swap + payload.slice(mid + 1), /damaged|checksum/i],
    ['truncated', payload.slice(0, Math.floor(payload.length * 0.6)), /incomplete|cut off/i],
    ['another model', codec.encodeShare({ ...view, modelId: other.id }, other), /other-model.*does not have/i],
    ['another build', codec.encodeShare({ ...view, modelSha256: build.sha256 }, build), /different build/i],
    ['a newer format', withVersion(payload, codec.SHARE_FORMAT + 1), /newer version/i],
    ['an unknown time grid', withGridIndex(payload, 15), /unknown time grid #15; this app knows uniform, quadratic, linear, signal/],
    ['markup in the model id', withModelId(payload, '<img src=x onerror="window.__pwned=1">'), /impossible model id|<img src=x/],
  ];
  for (const [what, bad, re] of cases) {
    await p.goto('about:blank');
    await p.goto(`${base}#s=${bad}`);
    const status = await waitStatus(p, ['ready', 'done', 'error']);
    await p.waitForSelector(`${byTest('share-error')}:not([hidden])`, { timeout: 10_000 });
    // the default observation may still be on its way
    await p.waitForFunction(() => /^ex:/.test(document.querySelector('[data-testid="source"]').value), null, { timeout: 30_000 });
    const r = await p.evaluate(() => ({
      text: document.querySelector('#share-error-text').textContent,
      origin: window.__humanmac.origin,
      source: document.querySelector('[data-testid="source"]').value,
      imgs: document.querySelectorAll('img').length + document.querySelectorAll('[data-testid="share-error"] *').length - 2,
      pwned: window.__pwned === 1,
    }));
    console.log(`  ${what}: status ${status}; "${r.text}"`);
    assert.equal(status, 'ready', `${what}: the app opens its default view`);
    assert.match(r.text, re, what);
    assert.match(r.text, /Could not open the shared link/);
    assert.equal(r.origin, null, `${what}: no samples from the link`);
    assert.match(r.source, /^ex:/, `${what}: the default example is the observation`);
    assert.equal(r.imgs, 0);
    assert.equal(r.pwned, false);
  }
  // still usable: a prediction runs, and the banner can be dismissed
  await setField(p, 'samples', 2);
  await setField(p, 'steps', 10);
  await predict(p);
  assert.equal((await p.evaluate(() => window.__humanmac.samples)).length, 2);
  await p.click(byTest('share-error-close'));
  assert.equal(await p.locator(byTest('share-error')).isHidden(), true);
  assert.deepEqual(fresh.errors, []);
});

test('export: JSON in the CLI format and a BVH that reads back to the shown positions', async () => {
  await setField(page, 'samples', 10);
  await setField(page, 'steps', STEPS);
  await predict();
  const shown = await samplesOf(page);
  const m = await page.evaluate(() => window.__humanmac.model);

  const [dl] = await Promise.all([page.waitForEvent('download'), page.click(byTest('export-json'))]);
  const json = JSON.parse(readFileSync(await dl.path(), 'utf8'));
  assert.match(dl.suggestedFilename(), /\.json$/);
  for (const k of ['model', 'fps', 't_his', 't_pred', 'joints', 'parents', 'windows']) assert.ok(k in json, `field ${k}`);
  assert.equal(json.model, m.id);
  assert.equal(json.fps, m.fps);
  assert.deepEqual([json.steps, json.grid], [STEPS, GRID]);
  assert.deepEqual(json.joints, m.joints);
  assert.equal(json.windows.length, 1);
  const w = json.windows[0];
  assert.equal(w.samples.length, 10);
  assert.equal(w.observed.length, m.H);
  assert.equal(w.samples[0].length, m.N);
  assert.equal(w.samples[0][0].length, m.J);
  const flat = w.samples.map((s) => s.flat(2));
  const jsonErr = maxJointDistance(flat, shown);
  console.log(`  export-json: ${dl.suggestedFilename()}, ${w.samples.length} samples x ${w.samples[0].length} frames x ${m.J} joints${w.ground_truth ? `, ground truth ${w.ground_truth.length} frames` : ''}; ${(jsonErr * 1000).toFixed(4)} mm from the shown samples`);
  assert.ok(jsonErr < 1e-4);

  // highlight sample #4 (end-pose layout: each sample has its own place), export it
  await page.click(`${byTest('layout')} button[data-layout="end"]`);
  await page.waitForTimeout(300);
  const pos = await page.evaluate(() => window.__humanmac.sampleScreen(3));
  await page.mouse.click(pos.x, pos.y);
  assert.equal(await page.evaluate(() => window.__humanmac.selected), 3);
  await page.click(`${byTest('layout')} button[data-layout="overlay"]`);
  const [bd] = await Promise.all([page.waitForEvent('download'), page.click(byTest('export-bvh'))]);
  const text = readFileSync(await bd.path(), 'utf8');
  assert.match(bd.suggestedFilename(), /sample4\.bvh$/);
  assert.match(text, /^HIERARCHY/);
  const back = await page.evaluate((t) => window.__humanmac.readBvh(t), text);
  assert.equal(back.frames, m.N);
  assert.equal(back.joints, m.J);
  assert.equal(back.fps, m.fps);
  const bvhErr = maxJointDistance([back.data], [shown[3]]);
  console.log(`  export-bvh: ${bd.suggestedFilename()} (${(text.length / 1024).toFixed(0)} KB), read back with readModelBvh: ${(bvhErr * 1000).toFixed(4)} mm from sample #4 as shown`);
  assert.ok(bvhErr < 1e-3);
});

/** Open the teaching view and wait for its traced run. */
async function openTeach() {
  await page.click(byTest('teach'));
  await page.waitForFunction(() => {
    const t = window.__humanmac.teach;
    return t.open && !t.busy && (t.steps > 0 || t.error);
  }, null, { timeout: 300_000, polling: 100 });
  const t = await page.evaluate(() => window.__humanmac.teach);
  assert.equal(t.error, null);
  assert.ok(['ready', 'done'].includes(await page.evaluate(() => document.body.dataset.status)));
  return t;
}

const canvasHash = () => page.evaluate(() => ['teach-mask', 'teach-spec-x', 'teach-spec-x0'].map((id) => {
  const s = document.querySelector(`[data-testid="${id}"]`).toDataURL();
  let h = 0;
  for (let i = 0; i < s.length; i++) h = (h * 31 + s.charCodeAt(i)) >>> 0;
  return h;
}));

test('teaching view: predict mode, slider over the steps, the branches and spectra change', async () => {
  await setField(page, 'mode', 'predict');
  const t = await openTeach();
  const m = await page.evaluate(() => window.__humanmac.model);
  assert.equal(t.steps, STEPS);
  assert.equal(t.mode, 'predict');
  assert.equal(await page.locator(byTest('teach-step')).getAttribute('max'), String(STEPS - 1));
  const status = await page.locator(byTest('teach-status')).textContent();
  if (GRID !== 'uniform') assert.match(status, new RegExp(`^One [A-Z+]+ run on the ${GRID} time grid of sample #1`));
  else assert.doesNotMatch(status, /grid/);
  const at = async (i) => {
    await page.locator(byTest('teach-step')).fill(String(i));
    await page.waitForFunction((i) => window.__humanmac.teach.step === i, i);
    await page.waitForTimeout(50);
    return { hash: await canvasHash(), text: await page.locator(byTest('teach-step-text')).textContent(), info: await page.evaluate(() => window.__humanmac.teach.info), b: await page.evaluate(() => window.__humanmac.teachBranches()) };
  };
  const first = await at(0);
  await page.screenshot({ path: join(SHOTS, 'teach-first-step.png') });
  const last = await at(STEPS - 1);
  await page.screenshot({ path: join(SHOTS, 'teach-last-step.png') });
  const dKnown = await page.evaluate((n) => [window.__humanmac.teachKnownDistance(0), window.__humanmac.teachKnownDistance(n - 1)], STEPS);
  const mask = await page.evaluate(() => window.__humanmac.teachMask());
  const diff = (a, b) => Math.max(...a.map((v, i) => Math.abs(v - b[i])));
  console.log(`  teach (predict, ${STEPS} steps): "${first.text}" -> "${last.text}"; noisy observation ${(dKnown[0] * 100).toFixed(1)} cm -> ${(dKnown[1] * 100).toFixed(2)} cm from the observation; x0 changed by up to ${diff(first.b.x0, last.b.x0).toFixed(3)} m; canvases ${first.hash.join('/')} -> ${last.hash.join('/')}`);
  assert.notEqual(first.text, last.text);
  assert.ok(first.info.t > last.info.t);
  assert.equal(last.info.tPrev, 0);
  assert.notEqual(first.hash[1], last.hash[1], 'the x spectrum heat map changes');
  assert.notEqual(first.hash[2], last.hash[2], 'the x0 spectrum heat map changes');
  assert.equal(first.hash[0], last.hash[0], 'the predict mask does not change');
  assert.ok(dKnown[1] < dKnown[0] / 5, 'the noisy observation branch approaches the observation');
  assert.ok(diff(first.b.merged, last.b.merged) > 0.01);
  assert.deepEqual(mask, Array.from({ length: m.N }, (_, f) => (f < m.H ? m.J - 1 : 0)), 'predict: the observed frames are known');
  // play steps through by itself
  await at(0);
  await page.click(byTest('teach-play'));
  await page.waitForFunction(() => window.__humanmac.teach.step >= 3, null, { timeout: 10_000 });
  await page.click(byTest('teach-play'));
  assert.equal(await page.evaluate(() => window.__humanmac.teach.playing), false);
  await page.click(byTest('teach-close'));
  assert.equal(await page.locator(byTest('teach-panel')).isHidden(), true);
});

test('teaching view: switch (target frames, released once t <= late_t) and control (parts over the window)', async () => {
  const m = await page.evaluate(() => window.__humanmac.model);
  // switch: draw a target from the rest pose
  await setField(page, 'mode', 'switch');
  await page.click(byTest('edit-target'));
  await page.click(byTest('editor-from-rest'));
  await page.click(byTest('editor-done'));
  const M = Number(await page.locator(byTest('switch-frames')).inputValue());
  const t = await openTeach();
  assert.equal(t.mode, 'switch');
  const early = await page.evaluate(() => window.__humanmac.teachMask(0));
  const late = await page.evaluate((n) => window.__humanmac.teachMask(n - 1), t.steps);
  await page.locator(byTest('teach-step')).fill(String(t.steps - 1));
  await page.waitForFunction((i) => window.__humanmac.teach.step === i, t.steps - 1);
  const info = await page.evaluate(() => window.__humanmac.teach.info);
  const knownEnd = early.slice(m.N - M).every((n) => n === m.J - 1);
  console.log(`  teach (switch, last ${M} frames hold the target): target frames known early: ${knownEnd}; at the last step (t=${info.t}) released: ${late.slice(m.H).every((n) => n === 0)}`);
  assert.ok(knownEnd, 'switch: the target frames are known');
  assert.ok(early.slice(m.H, m.N - M).every((n) => n === 0), 'switch: the frames between are free');
  // the reference releases the target once t <= late_t (200); the web models hold it (late_t = 0)
  const releases = MANIFEST.late_t > 0;
  assert.equal(info.late, releases);
  if (releases) assert.ok(late.slice(m.H).every((n) => n === 0), 'switch: the target is released once t <= late_t');
  else assert.ok(late.slice(m.N - M).every((n) => n === m.J - 1), 'switch: the target is held to the last step (late_t = 0)');
  await page.screenshot({ path: join(SHOTS, 'teach-switch.png') });
  await page.click(byTest('teach-close'));

  // control: the left arm follows the clip's real continuation
  await setField(page, 'mode', 'control');
  await page.check(byTest('parts-left_arm'));
  const hasGt = await page.evaluate(() => window.__humanmac.track.hasGt);
  if (!hasGt) await setField(page, 'control-reference', '0');
  const c = await openTeach();
  assert.equal(c.mode, 'control');
  const mask = await page.evaluate(() => window.__humanmac.teachMask());
  const arm = m.groups.left_arm.length;
  console.log(`  teach (control, left arm): ${mask[m.H]} of ${m.J - 1} joints known after the observation (the arm has ${arm})`);
  assert.ok(mask.slice(m.H).every((n) => n === arm));
  await page.screenshot({ path: join(SHOTS, 'teach-control.png') });
  await page.click(byTest('teach-close'));
  assert.deepEqual(app.errors, []);
});
