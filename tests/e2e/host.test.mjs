/**
 * The built app on a plain static host (tests/e2e/static-server.mjs: no
 * COOP/COEP or CSP headers, as GitHub Pages serves) with its service worker:
 * the first visit reloads once and is cross-origin isolated (WebAssembly
 * threads), a reload works with the host gone (offline), a share link's
 * samples are drawn while the model download is still held by the server,
 * and the model list states each file's size and accuracy. On `vite preview`
 * (headers from the server) the page does not reload and the service worker
 * keeps the server's Content-Security-Policy. WebGPU on SwiftShader warns.
 */
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { after, test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { tsImport } from 'tsx/esm/api';
import { appUrl, byTest, launch, setField, waitStatus } from './lib.mjs';
import { serveStatic } from './static-server.mjs';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const DIST = join(ROOT, 'dist');
const facts = await tsImport(join(ROOT, 'src/model-facts.ts'), import.meta.url);
const { parseManifest } = await tsImport(join(ROOT, 'src/manifest.ts'), import.meta.url);
const INDEX = JSON.parse(readFileSync(join(ROOT, 'public/models/index.json'), 'utf8')).models;
const DEFAULT = INDEX.find((m) => m.default) ?? INDEX[0];
const MANIFEST = JSON.parse(readFileSync(join(ROOT, 'public/models', DEFAULT.manifest), 'utf8'));

const open = [];
after(async () => {
  for (const x of open.reverse()) await x.close();
});
async function browser(opts) {
  const b = await launch(opts);
  open.push(b);
  return b;
}
async function server(opts) {
  const s = await serveStatic(DIST, opts);
  open.push(s);
  return s;
}

/** Ask the controlling service worker (web/sw.ts) for `type` ('status' | 'complete'). */
const askSw = (page, type) => page.evaluate((type) => new Promise((res, rej) => {
  const c = new MessageChannel();
  c.port1.onmessage = (e) => res(e.data);
  const w = navigator.serviceWorker.controller;
  if (!w) rej(new Error('no service worker controls the page'));
  else w.postMessage({ type }, [c.port2]);
}), type);

async function predict(page) {
  await page.click(byTest('predict'));
  const s = await waitStatus(page, ['done', 'error'], 300_000);
  assert.equal(s, 'done', await page.locator(byTest('predict-error')).textContent());
  return page.evaluate(() => window.__humanmac.lastPrediction);
}

const made = {}; // the link made by the first test, and its samples

test('static host without COOP/COEP: the service worker reloads the first visit once, isolated, with threads; it predicts', async () => {
  const host = await server();
  const head = await fetch(host.url);
  assert.equal(head.headers.get('cross-origin-opener-policy'), null, 'the host sends no COOP');
  assert.equal(head.headers.get('cross-origin-embedder-policy'), null, 'the host sends no COEP');

  // without the service worker (blocked): not isolated, one thread
  const plain = await browser();
  await plain.page.goto(`${host.url}?threads=3`);
  assert.equal(await waitStatus(plain.page, ['ready', 'error']), 'ready');
  const before = await plain.page.evaluate(() => ({ coi: crossOriginIsolated, backend: window.__humanmac.backend }));
  console.log(`  no service worker: crossOriginIsolated ${before.coi}; "${before.backend.reason}"`);
  assert.equal(before.coi, false);
  assert.equal(before.backend.threads, 1);
  await plain.close();

  const b = await browser({ serviceWorkers: 'allow' });
  const { page } = b;
  const navigations = host.requests.get('/') ?? 0;
  const t0 = Date.now();
  await page.goto(`${host.url}?threads=3`);
  assert.equal(await waitStatus(page, ['ready', 'error']), 'ready', await page.locator(byTest('model-error')).textContent());
  const firstMs = Date.now() - t0;
  const r = await page.evaluate(() => ({
    coi: crossOriginIsolated, sab: typeof SharedArrayBuffer, controlled: !!navigator.serviceWorker.controller,
    nav: performance.getEntriesByType('navigation')[0].type, backend: window.__humanmac.backend, cores: navigator.hardwareConcurrency,
    csp: document.querySelector('meta[http-equiv="Content-Security-Policy"]')?.content ?? null,
  }));
  console.log(`  first visit: ${firstMs} ms to ready; crossOriginIsolated ${r.coi}, navigation "${r.nav}", "${r.backend.reason}" (?threads=3; ${r.cores} cores here)`);
  assert.equal(r.coi, true, 'isolated through the service worker');
  assert.equal(r.sab, 'function');
  assert.equal(r.controlled, true);
  assert.equal(r.nav, 'reload', 'the first visit reloaded once under the service worker');
  assert.equal(host.requests.get('/') - navigations, 1, 'one navigation reached the host; the reload went through the service worker');
  assert.equal(r.backend.name, 'wasm');
  assert.equal(r.backend.threads, 3, 'with ?threads=3 the isolated worker runs 3 WebAssembly threads (1 without isolation)');
  assert.match(r.backend.reason, /3 threads/);
  assert.ok(r.csp?.includes("script-src 'self' 'wasm-unsafe-eval'"), 'the CSP meta is served');
  // the policy is in force on the page the service worker served: an inline script is refused
  b.cspExpected = true;
  const errorsBefore = b.errors.length;
  const inline = await page.evaluate(() => new Promise((res) => {
    let blocked = null;
    document.addEventListener('securitypolicyviolation', (e) => (blocked = e.effectiveDirective), { once: true });
    const el = document.createElement('script');
    el.textContent = 'window.__inlineRan = true';
    document.head.append(el);
    setTimeout(() => res({ ran: window.__inlineRan === true, blocked }), 200);
  }));
  b.cspExpected = false;
  b.errors.splice(errorsBefore); // the two console lines of that violation, provoked on purpose
  assert.deepEqual(inline, { ran: false, blocked: 'script-src-elem' }, 'the CSP blocks inline scripts on the served page');

  // with the default cores (all but one of hardwareConcurrency): more than one thread where there are more than 2 cores
  await page.goto(host.url);
  assert.equal(await waitStatus(page, ['ready', 'error']), 'ready');
  const def = await page.evaluate(() => ({ coi: crossOriginIsolated, backend: window.__humanmac.backend, cores: navigator.hardwareConcurrency }));
  console.log(`  default cores (${def.cores} here): "${def.backend.reason}"`);
  assert.equal(def.coi, true);
  if (def.cores > 2) assert.ok(def.backend.threads > 1);

  const last = await predict(page);
  const samples = await page.evaluate(() => window.__humanmac.samples.length);
  console.log(`  predicted ${last.K} x ${last.steps} ${last.sampler} in ${(last.ms / 1000).toFixed(2)} s, isolated`);
  assert.equal(samples, last.K);
  await page.click(byTest('share'));
  await page.waitForFunction(() => document.querySelector('[data-testid="share-url"]').value.length > 0, null, { timeout: 30_000 });
  made.hash = new URL(await page.locator(byTest('share-url')).inputValue()).hash;
  made.samples = await page.evaluate(() => window.__humanmac.samples.map((s) => Array.from(s)));
  made.page = page;
  made.host = host;
  made.browser = b;
  assert.deepEqual(b.errors, []);
});

test('offline after the first visit: the host is gone, a reload is ready and predicts', async () => {
  const { page, host, browser: b } = made;
  assert.ok(page, 'the previous test made the page');
  // the app asks the service worker to store the rest of the list once it is up
  let st;
  for (let i = 0; i < 600; i++) {
    st = await askSw(page, 'status');
    if (st.cached === st.total) break;
    await page.waitForTimeout(100);
  }
  console.log(`  service worker cache ${st.version}: ${st.cached} of ${st.total} files`);
  assert.equal(st.cached, st.total);
  await b.context.setOffline(true);
  await host.close();
  const t0 = Date.now();
  await page.reload();
  assert.equal(await waitStatus(page, ['ready', 'error']), 'ready', await page.locator(byTest('model-error')).textContent());
  const ms = Date.now() - t0;
  // the default example follows the model
  await page.waitForFunction(() => /^ex:/.test(document.querySelector('[data-testid="source"]').value) || !document.querySelector('[data-testid="file-error"]').hidden, null, { timeout: 30_000 });
  const r = await page.evaluate(() => ({ coi: crossOriginIsolated, online: navigator.onLine, ex: document.querySelector('[data-testid="source"]').value }));
  console.log(`  offline reload: ready in ${ms} ms (not a benchmark: bench/app-load.mjs times it); crossOriginIsolated ${r.coi}, navigator.onLine ${r.online}, observation ${r.ex}`);
  assert.equal(r.coi, true);
  assert.match(r.ex, /^ex:/, 'the default example came from the cache');
  const last = await predict(page);
  assert.equal(last.K, (await page.evaluate(() => window.__humanmac.samples)).length);
  // another model's file was never cached: it fails with a message, the app keeps working
  const other = INDEX.find((m) => m.id !== DEFAULT.id && m.manifest !== DEFAULT.manifest);
  if (other) {
    await page.selectOption(byTest('model'), other.id);
    await page.waitForFunction(() => !document.querySelector('[data-testid="model-error"]').hidden, null, { timeout: 60_000 });
    const msg = await page.locator(byTest('model-error')).textContent();
    console.log(`  offline, ${other.id}: "${msg}"`);
    assert.match(msg, /could not download/);
    assert.equal(await waitStatus(page, ['done', 'ready', 'error']), 'done', 'the cached model keeps working');
  }
  await b.context.setOffline(false);
  assert.deepEqual(b.errors.filter((e) => !/Failed to load resource|net::ERR_INTERNET_DISCONNECTED/.test(e)), []);
});

test('share link on a cold profile: the samples are drawn while the model download is held', async () => {
  assert.ok(made.hash, 'the first test made a link');
  const host = await server({ hold: (p) => p.endsWith('.onnx') });
  const b = await browser({ serviceWorkers: 'allow' });
  const { page } = b;
  const t0 = Date.now();
  await page.goto(`${host.url}${made.hash}`);
  await page.waitForFunction(() => performance.getEntriesByName('link-samples-drawn').length > 0, null, { timeout: 60_000, polling: 20 });
  const wall = Date.now() - t0;
  const r = await page.evaluate(() => ({
    status: document.body.dataset.status, origin: window.__humanmac.origin, marks: window.__humanmac.marks, nav: performance.getEntriesByType('navigation')[0].type,
    drawn: performance.getEntriesByName('link-samples-drawn')[0].startTime, screen: window.__humanmac.sampleScreen(0),
    predict: document.querySelector('[data-testid="predict"]').disabled, resample: document.querySelector('[data-testid="resample"]').disabled,
    load: document.querySelector('[data-testid="shared-info"]')?.textContent ?? '',
  }));
  // the samples can be drawn before the page even asks for the model: wait for its request to reach the host
  for (let i = 0; i < 300 && host.held < 1; i++) await new Promise((res) => setTimeout(res, 100));
  const held = host.held;
  console.log(`  link opened: samples drawn ${wall} ms after opening it (${r.drawn.toFixed(0)} ms into the ${r.nav === 'reload' ? 'reloaded ' : ''}page); model requests held by the host: ${held}; status "${r.status}"`);
  assert.ok(held >= 1, 'the model download is waiting on the host');
  assert.equal(r.status, 'loading', 'the model is still loading');
  assert.equal(r.origin, 'link');
  assert.ok(Number.isNaN(r.marks.modelLoaded), 'no model yet');
  assert.ok(r.screen, 'the view has drawn the samples');
  assert.equal(r.predict, true, 'Predict waits for the model');
  assert.equal(r.resample, true, 'Re-sample waits for the model');
  const got = await page.evaluate(() => window.__humanmac.samples.map((s) => Array.from(s)));
  assert.equal(got.length, made.samples.length);
  let worst = 0;
  for (let k = 0; k < got.length; k++) for (let i = 0; i < got[k].length; i++) worst = Math.max(worst, Math.abs(got[k][i] - made.samples[k][i]));
  assert.ok(worst < 1e-3, `the link's samples are the ones shared (off by ${worst} m)`);
  // release the download: the model loads behind the samples, which stay; Re-sample runs it
  host.release();
  assert.equal(await waitStatus(page, ['done', 'error'], 120_000), 'done', await page.locator(byTest('model-error')).textContent());
  const after = await page.evaluate(() => ({ origin: window.__humanmac.origin, n: window.__humanmac.samples.length, coi: crossOriginIsolated }));
  assert.deepEqual(after, { origin: 'link', n: made.samples.length, coi: true });
  await page.click(byTest('resample'));
  assert.equal(await waitStatus(page, ['done', 'error'], 300_000), 'done');
  assert.equal(await page.evaluate(() => window.__humanmac.origin), 'model');
  assert.deepEqual(b.errors, []);
});

test('vite preview (COOP/COEP from the server): no reload; the service worker keeps the CSP header; the model list states sizes and accuracy', async () => {
  const b = await browser({ serviceWorkers: 'allow' });
  const { page } = b;
  await page.goto(appUrl());
  assert.equal(await waitStatus(page, ['ready', 'error']), 'ready');
  const first = await page.evaluate(() => ({ coi: crossOriginIsolated, nav: performance.getEntriesByType('navigation')[0].type }));
  assert.deepEqual(first, { coi: true, nav: 'navigate' }, 'already isolated: no reload');
  await page.waitForFunction(() => !!navigator.serviceWorker.controller, null, { timeout: 30_000 });
  const h = await page.evaluate(async () => {
    const r = await fetch('./index.html');
    return { csp: r.headers.get('content-security-policy'), coep: r.headers.get('cross-origin-embedder-policy'), coop: r.headers.get('cross-origin-opener-policy') };
  });
  console.log(`  index.html through the service worker: COOP ${h.coop}, COEP ${h.coep}, CSP header ${h.csp ? `"${h.csp.slice(0, 40)}..."` : 'none'}`);
  assert.equal(h.coop, 'same-origin');
  assert.equal(h.coep, 'require-corp');
  const preview = await (await fetch(new URL('index.html', appUrl()))).headers.get('content-security-policy');
  assert.ok(preview, 'vite preview sends a CSP header');
  assert.equal(h.csp, preview, 'the service worker keeps the server\'s CSP header');

  // the model list: each option names its file's size and ADE against the default, from the manifests
  await page.waitForFunction(() => [...document.querySelectorAll('[data-testid="model"] option')].every((o) => / MB · /.test(o.textContent)), null, { timeout: 30_000 });
  const options = await page.evaluate(() => [...document.querySelectorAll('[data-testid="model"] option')].map((o) => ({ id: o.value, text: o.textContent })));
  const manifests = INDEX.map((e) => parseManifest(JSON.parse(readFileSync(join(ROOT, 'public/models', e.manifest), 'utf8')), e.id));
  const refs = facts.referenceOf(manifests, DEFAULT.id);
  for (const o of options) {
    const m = manifests.find((x) => x.id === o.id);
    console.log(`  model list: "${o.text}"`);
    assert.ok(o.text.includes(facts.sizeMB(m.bytes)), `${o.id}: its size`);
    assert.ok(o.text.endsWith(facts.modelFacts(m, refs.get(m.id), DEFAULT.id)), `${o.id}: its facts`);
    if (o.id !== DEFAULT.id && refs.get(o.id).id === DEFAULT.id && facts.compareAde(m, refs.get(o.id))) assert.match(o.text, /ADE [+−]\d+\.\d% vs default/);
  }
  assert.ok(MANIFEST.bytes > 0);
  assert.deepEqual(b.errors, []);
});

test('WebGPU on a software adapter (SwiftShader) warns and suggests WebAssembly', async () => {
  const b = await browser({ args: ['--enable-unsafe-webgpu'] });
  const { page } = b;
  await page.goto(appUrl('webgpu=1'));
  assert.equal(await waitStatus(page, ['ready', 'error'], 180_000), 'ready', await page.locator(byTest('model-error')).textContent());
  const info = await page.evaluate(async () => {
    const a = await navigator.gpu?.requestAdapter();
    return a ? { vendor: a.info.vendor, architecture: a.info.architecture, fallback: a.info.isFallbackAdapter } : null;
  });
  const text = await page.locator(byTest('backend')).textContent();
  const name = await page.locator(byTest('backend')).getAttribute('data-backend');
  console.log(`  adapter ${JSON.stringify(info)}; backend "${name}": "${text}"`);
  if (name !== 'webgpu') {
    // WebGPU did not start here: the fallback says why, and there is nothing to warn about
    assert.match(text, /WebGPU (is not available|has no adapter|failed)/);
    return;
  }
  if (info && (info.architecture === 'swiftshader' || info.fallback)) assert.match(text, /⚠ WebGPU runs on .*software.*untick WebGPU to use WebAssembly/);
  else assert.doesNotMatch(text, /software/);
  // unticking it goes back to WebAssembly without the warning
  await setField(page, 'steps', 4);
  await page.locator(byTest('webgpu')).uncheck();
  assert.equal(await waitStatus(page, ['ready', 'error'], 120_000), 'ready');
  const back = await page.locator(byTest('backend')).textContent();
  assert.doesNotMatch(back, /⚠/);
  assert.equal(await page.locator(byTest('backend')).getAttribute('data-backend'), 'wasm');
  assert.deepEqual(b.errors, []);
});
