/**
 * The WebGPU path: Chromium launched with --enable-unsafe-webgpu. Either the
 * network runs on WebGPU and predicts, or the app falls back to WebAssembly
 * and says why, next to the toggle. Both are fine here; silence is not.
 */
import assert from 'node:assert/strict';
import { after, before, test } from 'node:test';
import { appUrl, byTest, launch, setField, waitStatus } from './lib.mjs';

let app;
let page;
before(async () => {
  app = await launch({ args: ['--enable-unsafe-webgpu'] });
  page = app.page;
});
after(async () => {
  await app?.close();
});

test('WebGPU runs or falls back cleanly with the reason shown', async () => {
  await page.goto(appUrl());
  assert.equal(await waitStatus(page, ['ready', 'error']), 'ready');
  const env = await page.evaluate(async () => {
    const gpu = navigator.gpu;
    let adapter = null;
    if (gpu) {
      try {
        adapter = await gpu.requestAdapter();
      } catch {
        adapter = null;
      }
    }
    return { hasGpu: !!gpu, adapter: !!adapter };
  });
  const toggle = page.locator(byTest('webgpu'));
  const disabled = await toggle.isDisabled();
  console.log(`  navigator.gpu: ${env.hasGpu ? 'present' : 'absent'}, adapter: ${env.adapter ? 'yes' : 'none'}; toggle ${disabled ? 'disabled' : 'enabled'}`);
  if (!env.hasGpu) {
    assert.ok(disabled, 'no WebGPU: the toggle is disabled');
    assert.match(await page.locator(byTest('backend')).textContent(), /WebGPU is not available/);
    return;
  }
  assert.ok(!disabled);
  // software WebGPU (no GPU here) takes seconds per step, and its first run at a new batch size compiles the
  // kernels again (about 100 s here): the batch is set before the switch, so the warm-up that follows the load
  // runs at it and the prediction below reuses those kernels
  await setField(page, 'steps', 4);
  await setField(page, 'samples', 2);
  await toggle.check();
  const status = await waitStatus(page, ['ready', 'error'], 120_000);
  const backend = await page.locator(byTest('backend')).textContent();
  const name = await page.locator(byTest('backend')).getAttribute('data-backend');
  console.log(`  after enabling WebGPU: status ${status}, backend "${name}": "${backend}"`);
  assert.equal(status, 'ready', await page.locator(byTest('model-error')).textContent());
  if (name === 'webgpu') {
    assert.match(backend, /WebGPU/);
  } else {
    assert.equal(name, 'wasm');
    assert.match(backend, /WebGPU (is not available|has no adapter|failed)/, 'the fallback says why');
  }
  const t0 = Date.now();
  await page.click(byTest('predict'));
  // the prediction waits for the warm-up's call under way (then ends the warm-up); a loaded CI machine gets 5 minutes
  assert.equal(await waitStatus(page, ['done', 'error'], 300_000), 'done', await page.locator(byTest('predict-error')).textContent());
  const wall = (Date.now() - t0) / 1000;
  const last = await page.evaluate(() => window.__humanmac.lastPrediction);
  console.log(`  predicted on ${name}: K=${last.K}, ${last.steps} steps in ${(last.ms / 1000).toFixed(2)} s (${wall.toFixed(1)} s from the click, the warm-up's last call included)`);
  assert.deepEqual(app.errors, [], 'no console errors');
});

test('without the flag: WebGPU is requested (?webgpu=1) and the fallback, if any, is explained', async () => {
  const plain = await launch();
  try {
    await plain.page.goto(appUrl('webgpu=1'));
    assert.equal(await waitStatus(plain.page, ['ready', 'error']), 'ready');
    const backend = await plain.page.locator(byTest('backend')).textContent();
    const name = await plain.page.locator(byTest('backend')).getAttribute('data-backend');
    const gpu = await plain.page.evaluate(() => !!navigator.gpu);
    console.log(`  no flag: navigator.gpu ${gpu ? 'present' : 'absent'}; backend "${name}": "${backend}"`);
    if (name !== 'webgpu') assert.match(backend, /WebGPU (is not available|has no adapter|failed)/);
    await setField(plain.page, 'steps', 4);
    await setField(plain.page, 'samples', 2);
    await plain.page.click(byTest('predict'));
    assert.equal(await waitStatus(plain.page, ['done', 'error'], 120_000), 'done');
    assert.deepEqual(plain.errors, []);
  } finally {
    await plain.close();
  }
});
