/**
 * The app's main paths in a real Chromium against the production build:
 * first load, predict, a non-blank canvas, cancel, the cached second visit,
 * bad files and bad models. One browser profile for the file, in order.
 */
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { after, before, test } from 'node:test';
import { MALFORMED_BVH, syntheticBvh, unmappableBvh } from './bvh-fixture.mjs';
import { SHOTS, appUrl, byTest, launch, pngStats, setField, waitStatus } from './lib.mjs';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const INDEX = JSON.parse(readFileSync(join(ROOT, 'public/models/index.json'), 'utf8'));
const MANIFEST = JSON.parse(readFileSync(join(ROOT, 'public/models', (INDEX.models.find((m) => m.default) ?? INDEX.models[0]).manifest), 'utf8'));
const GRID = MANIFEST.default_grid ?? 'uniform';

let app;
let page;

before(async () => {
  app = await launch();
  page = app.page;
});
after(async () => {
  await app?.close();
});

/** Samples as plain arrays (a cheap fingerprint to see that the scene did not change). */
const fingerprint = () => page.evaluate(() => {
  const s = window.__humanmac.samples;
  if (!s) return null;
  let sum = 0;
  for (const a of s) for (let i = 0; i < a.length; i += 7) sum += a[i];
  return `${s.length}:${sum.toFixed(6)}`;
});

test('first load: download progress, model ready, cross-origin isolated', async () => {
  const t0 = Date.now();
  await page.goto(appUrl());
  // the progress indicator is visible while the model downloads
  const sawProgress = await page.waitForFunction(() => {
    const el = document.querySelector('[data-testid="load-progress"]');
    return (el && !el.hidden && /MB|cache|Checking|Starting|Warming/.test(el.textContent)) || document.body.dataset.status !== 'loading';
  }, null, { timeout: 60_000, polling: 20 }).then(() => page.evaluate(() => document.querySelector('[data-testid="load-progress"]').textContent.trim()));
  const status = await waitStatus(page, ['ready', 'error']);
  const loadS = (Date.now() - t0) / 1000;
  assert.equal(status, 'ready', await page.locator(byTest('model-error')).textContent());
  const info = await page.evaluate(() => ({
  coi: crossOriginIsolated,
    backend: document.querySelector('[data-testid="backend"]').textContent,
    mark: performance.getEntriesByName('model-loaded')[0]?.startTime,
    progressHidden: document.querySelector('[data-testid="load-progress"]').hidden,
  }));
  console.log(`  first load: ready after ${loadS.toFixed(2)} s (model-loaded mark at ${(info.mark / 1000).toFixed(2)} s); progress seen: "${sawProgress}"; ${info.backend}`);
  assert.equal(info.coi, true, 'crossOriginIsolated');
  assert.match(info.backend, /WebAssembly, \d+ thread/);
  assert.ok(info.mark > 0, 'performance mark model-loaded');
  assert.ok(info.progressHidden, 'progress hidden once ready');
  // the settings are the default model's: its time grid and step count, each marked as the default
  const sel = await page.evaluate(() => {
    const pick = (id) => {
      const el = document.querySelector(`[data-testid="${id}"]`);
      return { value: el.value, label: el.selectedOptions[0]?.textContent, options: [...el.options].map((o) => o.value), disabled: el.disabled };
    };
    return { grid: pick('grid'), steps: pick('steps'), sampler: pick('sampler') };
  });
  console.log(`  defaults of ${MANIFEST.id}: grid "${sel.grid.label}", steps "${sel.steps.label}" (of ${sel.steps.options.join(', ')}), sampler ${sel.sampler.value}`);
  assert.equal(sel.grid.value, GRID);
  assert.equal(sel.steps.value, String(MANIFEST.default_steps));
  assert.match(sel.grid.label, /\(default\)$/);
  assert.match(sel.steps.label, /\(default\)$/);
  assert.equal(sel.sampler.value, MANIFEST.default_sampler);
  assert.deepEqual(sel.grid.options, ['uniform', 'linear', 'quadratic', 'signal']);
  assert.equal(sel.grid.disabled, false);
  if (GRID === 'linear') {
    // the H36M default is on the linear grid, whose step list is not the uniform grid's divisors of 1000
    assert.deepEqual(sel.steps.options.map(Number), [4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 100]);
    assert.ok(sel.steps.options.map(Number).includes(MANIFEST.default_steps));
  }
});

/** Longest gap between animation frames and the long tasks over `ms` (a baseline when idle). */
const watchMainThread = (until) => page.evaluate((until) => new Promise((resolve) => {
  const long = [];
  const obs = new PerformanceObserver((l) => { for (const e of l.getEntries()) long.push(e.duration); });
  obs.observe({ type: 'longtask' });
  const gaps = [];
  let last = performance.now();
  const t0 = last;
  window.__humanmac.resetWork();
  const tick = (now) => {
    gaps.push(now - last);
    last = now;
    const over = typeof until === 'number' ? now - t0 > until : document.body.dataset.status !== until;
    if (!over) return requestAnimationFrame(tick);
    obs.disconnect();
    gaps.sort((a, b) => b - a);
    resolve({ frames: gaps.length, maxGap: gaps[0] ?? 0, p95Gap: gaps[Math.floor(gaps.length * 0.05)] ?? 0, long: long.length, maxLong: Math.max(0, ...long), work: window.__humanmac.work });
  };
  requestAnimationFrame(tick);
}), until);

const fmt = (w) => `${w.frames} frames, longest gap ${w.maxGap.toFixed(0)} ms (95th pct ${w.p95Gap.toFixed(0)} ms), ${w.long} long tasks (max ${w.maxLong.toFixed(0)} ms); the app's own work: animation frame max ${w.work.frame.toFixed(1)} ms, worker-message handler max ${w.work.message.toFixed(1)} ms`;

test('predict with the defaults: K samples drawn, main thread stays responsive', async () => {
  const K = Number(await page.locator(byTest('samples')).inputValue());
  const steps = Number(await page.locator(byTest('steps')).inputValue());
  const idle = await watchMainThread(3000);
  const t0 = Date.now();
  await page.click(byTest('predict'));
  await waitStatus(page, 'sampling', 10_000);
  const busyP = watchMainThread('sampling');
  await page.waitForFunction(() => /step [1-9]/.test(document.querySelector('[data-testid="progress"]').textContent), null, { timeout: 60_000 });
  const progress = await page.locator(byTest('progress')).textContent();
  const status = await waitStatus(page, ['done', 'error'], 300_000);
  const busy = await busyP;
  const wall = (Date.now() - t0) / 1000;
  assert.equal(status, 'done', await page.locator(byTest('predict-error')).textContent());
  const r = await page.evaluate(() => {
    const h = window.__humanmac;
    const s = h.samples;
    const { N, J } = h.model;
    let spread = 0; // the samples differ from each other (a stochastic model)
    for (let j = 0; j < J * 3; j++) spread += Math.abs(s[0][(N - 1) * J * 3 + j] - s[1][(N - 1) * J * 3 + j]);
    return {
      n: s.length, len: s[0].length, model: h.model, last: h.lastPrediction, renderer: h.renderer, spread,
      nav: performance.getEntriesByName('first-prediction-done')[0]?.startTime,
      finite: s.every((a) => a.every(Number.isFinite)),
    };
  });
  console.log(`  predict: K=${r.n}, ${steps} steps (${r.last.sampler}) in ${(r.last.ms / 1000).toFixed(2)} s in the worker, ${wall.toFixed(2)} s click-to-done; progress showed "${progress.trim()}"`);
  console.log(`  main thread idle (3 s, playing): ${fmt(idle)}`);
  console.log(`  main thread while sampling:      ${fmt(busy)}`);
  console.log(`  WebGL: ${r.renderer.name}${r.renderer.software ? ' (software: 10 fps, no shadows/MSAA)' : ''}`);
  console.log(`  page load to first prediction done: ${(r.nav / 1000).toFixed(2)} s (performance mark first-prediction-done; localhost; first visit, so the model was downloaded)`);
  assert.equal(r.n, K);
  assert.equal(r.len, r.model.N * r.model.J * 3);
  assert.ok(r.finite, 'finite positions');
  assert.ok(r.spread > 1e-3, 'samples differ');
  assert.ok(r.nav > 0);
  assert.equal(r.last.grid, GRID);
  const note = await page.locator(byTest('predict-note')).textContent();
  if (GRID !== 'uniform') assert.match(note, new RegExp(`× ${steps} [A-Z+]+ steps, ${GRID} grid, in `));
  else assert.doesNotMatch(note, /grid/);
  // the app's own main-thread work stays under 50 ms; the gaps above also include the
  // browser's compositing and a CPU shared with the worker (and here, other jobs)
  assert.ok(busy.work.message < 50 && busy.work.frame < 50, `app work on the main thread: ${JSON.stringify(busy.work)}`);
});

test('the canvas shows the skeletons (screenshot is not blank)', async () => {
  await page.waitForTimeout(300);
  const png = await page.locator('[data-testid="canvas"]').screenshot({ path: join(SHOTS, 'predict-canvas.png') });
  await page.screenshot({ path: join(SHOTS, 'predict-page.png') });
  const st = await pngStats(page, png);
  console.log(`  canvas ${st.width}x${st.height}: luminance mean ${st.mean.toFixed(1)}, variance ${st.variance.toFixed(1)}, ${st.colours} distinct colours; saved ${SHOTS}/predict-*.png`);
  assert.ok(st.variance > 20, `canvas looks blank (variance ${st.variance})`);
  assert.ok(st.colours > 20);
  // the view switches layouts and picks samples
  for (const l of ['grid', 'end', 'overlay']) {
    await page.click(`${byTest('layout')} button[data-layout="${l}"]`);
    await page.waitForTimeout(150);
    if (l === 'grid') await page.screenshot({ path: join(SHOTS, 'grid.png') });
  }
});

test('cancel stops sampling and keeps the previous samples', async () => {
  const before = await fingerprint();
  // 500 steps exist on the uniform grid only; a step count the new grid does not offer snaps to the nearest it does
  await setField(page, 'grid', 'uniform');
  await page.waitForFunction(() => document.querySelector('[data-testid="grid"]').value === 'uniform');
  const snapped = await page.locator(byTest('steps')).inputValue();
  const stepOpts = await page.locator(`${byTest('steps')} option`).evaluateAll((os) => os.map((o) => Number(o.value)));
  console.log(`  grid -> uniform: ${MANIFEST.default_steps} steps -> ${snapped}; steps offered ${stepOpts.join(', ')}`);
  assert.ok(stepOpts.every((n) => 1000 % n === 0) && stepOpts.includes(500), 'uniform: divisors of 1000');
  assert.ok(stepOpts.includes(Number(snapped)));
  // the default count if the uniform grid has it, else the nearest one it has (ties: the smaller)
  const nearest = stepOpts.reduce((b, n) => (Math.abs(n - MANIFEST.default_steps) < Math.abs(b - MANIFEST.default_steps) ? n : b), stepOpts[0]);
  assert.equal(Number(snapped), nearest);
  await setField(page, 'steps', 500);
  await page.click(byTest('predict'));
  await waitStatus(page, 'sampling', 10_000);
  assert.equal(await page.locator(byTest('grid')).isDisabled(), true, 'the grid is fixed while sampling');
  await page.waitForFunction(() => /step ([3-9]|\d\d)/.test(document.querySelector('[data-testid="progress"]').textContent), null, { timeout: 60_000 });
  const t0 = Date.now();
  await page.click(byTest('cancel'));
  const status = await waitStatus(page, ['done', 'ready', 'error'], 20_000);
  const ms = Date.now() - t0;
  const note = await page.locator(byTest('predict-note')).textContent();
  console.log(`  cancel: back to "${status}" ${ms} ms after the click; note "${note}"`);
  assert.equal(status, 'done');
  assert.equal(await fingerprint(), before);
  assert.match(note, /Cancelled/);
  // back to the default grid: 500 is not offered there (linear: up to 100), so it snaps
  await setField(page, 'grid', GRID);
  if (GRID !== 'uniform') assert.equal(await page.locator(byTest('steps')).inputValue(), '100');
  await setField(page, 'steps', 20);
});

test('second visit starts from Cache Storage', async () => {
  const t0 = Date.now();
  await page.reload();
  await waitStatus(page, ['ready', 'error']);
  const s = (Date.now() - t0) / 1000;
  const backend = await page.locator(byTest('backend')).textContent();
  const cached = await page.evaluate(async () => (await caches.open('humanmac-models-v1').then((c) => c.keys())).map((r) => r.url));
  console.log(`  second visit: ready after ${s.toFixed(2)} s; cache holds ${cached.map((u) => u.replace(/^.*\//, '')).join(', ')}`);
  assert.match(backend, /from cache/);
  assert.ok(cached.some((u) => u.includes('sha256=')));
  // page load to first prediction with the defaults, the model coming from the cache
  await page.click(byTest('predict'));
  assert.equal(await waitStatus(page, ['done', 'error'], 300_000), 'done');
  const t = await page.evaluate(() => ({
    loaded: performance.getEntriesByName('model-loaded')[0].startTime,
    first: performance.getEntriesByName('first-prediction-done')[0].startTime,
    last: window.__humanmac.lastPrediction,
  }));
  console.log(`  page load to first prediction done (second visit): ${(t.first / 1000).toFixed(2)} s = model ready at ${(t.loaded / 1000).toFixed(2)} s + K=${t.last.K}, ${t.last.steps} ${t.last.sampler} steps in ${(t.last.ms / 1000).toFixed(2)} s`);
});

test('a malformed, an unmappable and a too-short BVH show an error and keep the scene', async () => {
  await setField(page, 'steps', 10);
  await page.click(byTest('predict'));
  await waitStatus(page, ['done', 'error'], 120_000);
  const before = await fingerprint();
  const cases = [
    ['broken.bvh', MALFORMED_BVH, /line \d+/],
    ['robot.bvh', unmappableBvh(), /cannot map/],
    ['blink.bvh', syntheticBvh({ frames: 20 }), /too short/],
  ];
  for (const [name, text, re] of cases) {
    await page.locator(byTest('file')).setInputFiles({ name, mimeType: 'text/plain', buffer: Buffer.from(text) });
    await page.waitForFunction(() => !document.querySelector('[data-testid="file-error"]').hidden, null, { timeout: 10_000 });
    const msg = await page.locator(byTest('file-error')).textContent();
    console.log(`  ${name}: "${msg.slice(0, 140)}${msg.length > 140 ? '…' : ''}"`);
    assert.match(msg, re);
    assert.ok(msg.includes(name), 'names the file');
    assert.equal(await page.evaluate(() => document.body.dataset.status), 'done');
    assert.equal(await fingerprint(), before, 'scene unchanged');
  }
  // a good file clears the error and replaces the observation
  await page.locator(byTest('file')).setInputFiles({ name: 'walk.bvh', mimeType: 'text/plain', buffer: Buffer.from(syntheticBvh({ frames: 400 })) });
  // (the file is read in the parse worker: wait for its frame count, not the "Reading walk.bvh…" line)
  await page.waitForFunction(() => document.querySelector('[data-testid="file-error"]').hidden && /walk\.bvh: \d+ frames/.test(document.querySelector('[data-testid="obs-info"]').textContent), null, { timeout: 10_000 });
  const info = await page.locator(byTest('obs-info')).textContent();
  console.log(`  walk.bvh (synthetic, 400 frames at 120 fps): "${info}"`);
  assert.equal(await fingerprint(), null, 'new observation, no samples yet');
  assert.deepEqual(app.errors, [], 'no console errors');
});

test('a BVH longer than the window: frame range picker, ground truth, ADE/FDE', async () => {
  const t = await page.evaluate(() => window.__humanmac.track);
  assert.ok(t.hasGt);
  const range = page.locator(byTest('obs-start'));
  const max = Number(await range.getAttribute('max'));
  await range.fill(String(Math.min(max, 30)));
  await page.waitForFunction(() => /frames 30–/.test(document.getElementById('obs-start-text').textContent), null, { timeout: 5000 });
  await setField(page, 'steps', 20);
  await page.click(byTest('predict'));
  assert.equal(await waitStatus(page, ['done', 'error'], 120_000), 'done');
  const r = await page.evaluate(() => {
    const h = window.__humanmac;
    return { errors: h.track.errors, shown: document.querySelector('[data-testid="metrics"]').textContent };
  });
  console.log(`  window start 30 of ${max}: ADE ${r.errors.ade.toFixed(3)} m, FDE ${r.errors.fde.toFixed(3)} m (best of K: #${r.errors.best + 1}); panel "${r.shown}"`);
  assert.ok(r.errors.ade > 0 && r.errors.ade < 3);
  assert.ok(r.errors.fde > 0 && r.errors.fde < 5);
  assert.ok(r.shown.includes(r.errors.ade.toFixed(3)));
});

test('a model that fails to load (sha mismatch, bad manifest) shows why and keeps the scene', async () => {
  const before = await fingerprint();
  // a second model in the index whose manifest or bytes are wrong
  await page.route('**/models/index.json', (route) => route.fulfill({
    contentType: 'application/json',
    body: JSON.stringify({ models: [
      { id: 'h36m-web.fp16', manifest: 'h36m-web.fp16.json', label: 'Human3.6M', default: true },
      { id: 'bad-sha', manifest: 'bad-sha.json', label: 'Broken (sha256)' },
      { id: 'bad-manifest', manifest: 'bad-manifest.json', label: 'Broken (manifest)' },
    ] }),
  }));
  const good = await (await fetch(new URL('models/h36m-web.fp16.json', page.url()))).json();
  await page.route('**/models/bad-sha.json', (route) => route.fulfill({ contentType: 'application/json', body: JSON.stringify({ ...good, id: 'bad-sha', sha256: '0'.repeat(64) }) }));
  await page.route('**/models/bad-manifest.json', (route) => route.fulfill({ contentType: 'application/json', body: JSON.stringify({ ...good, id: 'bad-manifest', channels: 47 }) }));
  await page.reload();
  await waitStatus(page, 'ready');
  await setField(page, 'steps', 10);
  await page.click(byTest('predict'));
  await waitStatus(page, 'done', 120_000);
  const kept = await fingerprint();
  for (const [id, re] of [['bad-sha', /sha256/], ['bad-manifest', /channels/]]) {
    await page.selectOption(byTest('model'), id);
    await page.waitForFunction(() => !document.querySelector('[data-testid="model-error"]').hidden, null, { timeout: 60_000 });
    const msg = await page.locator(byTest('model-error')).textContent();
    const status = await waitStatus(page, ['done', 'ready', 'error']);
    console.log(`  ${id}: "${msg}" (status ${status})`);
    assert.match(msg, re);
    assert.equal(status, 'done', 'the previous model keeps working');
    assert.equal(await page.locator(byTest('model')).inputValue(), 'h36m-web.fp16');
    assert.equal(await fingerprint(), kept, 'scene unchanged');
  }
  // and it still predicts
  await page.click(byTest('predict'));
  assert.equal(await waitStatus(page, ['done', 'error'], 120_000), 'done');
  await page.unrouteAll();
  // a first load that fails: status error, message by the model picker
  // the default model of the real index (the routes above are gone)
  const index = await (await fetch(new URL('models/index.json', page.url()))).json();
  const def = index.models.find((m) => m.default) ?? index.models[0];
  const defGood = await (await fetch(new URL(`models/${def.manifest}`, page.url()))).json();
  await page.route(`**/models/${def.manifest}`, (route) => route.fulfill({ contentType: 'application/json', body: JSON.stringify({ ...defGood, sha256: 'f'.repeat(64) }) }));
  await page.reload();
  assert.equal(await waitStatus(page, ['ready', 'error']), 'error');
  const msg = await page.locator(byTest('model-error')).textContent();
  console.log(`  failed first load: "${msg}"`);
  assert.match(msg, /sha256/);
  await page.unrouteAll();
  assert.ok(before !== undefined);
  assert.deepEqual(app.errors, [], 'no console errors');
});
