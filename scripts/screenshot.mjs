#!/usr/bin/env node
/**
 * docs/prediction.png: the built app (dist/, `npm run build`) in headless Chromium, one
 * default prediction (10 samples) in the grid layout, paused 1.6 s into the window.
 * With --pages DIR, also the whole page after a prediction at 1280x800 and at a
 * phone's 390x844 (DIR/page-1280x800.png, DIR/page-390x844.png).
 *
 *   npm run build && node scripts/screenshot.mjs [--out docs/prediction.png] [--pages /tmp/shots]
 */
import { spawn } from 'node:child_process';
import { createServer } from 'node:net';
import { mkdirSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..');
const VITE = join(ROOT, 'node_modules', 'vite', 'bin', 'vite.js');
const argv = process.argv.slice(2);
const out = resolve(ROOT, argv.includes('--out') ? argv[argv.indexOf('--out') + 1] : 'docs/prediction.png');
const pages = argv.includes('--pages') ? resolve(argv[argv.indexOf('--pages') + 1]) : null;
if (pages) mkdirSync(pages, { recursive: true });

const port = await new Promise((res, rej) => {
  const s = createServer();
  s.on('error', rej);
  s.listen(0, '127.0.0.1', () => {
    const { port: p } = s.address();
    s.close(() => res(p));
  });
});
const url = `http://127.0.0.1:${port}/`;
const server = spawn(process.execPath, [VITE, 'preview', '--host', '127.0.0.1', '--port', String(port), '--strictPort'], { cwd: ROOT, stdio: 'ignore' });
process.env.HUMANMAC_E2E_URL = url;
const { byTest, launch, waitStatus } = await import('../tests/e2e/lib.mjs');
let app;
try {
  for (let i = 0; ; i++) {
    try {
      if ((await fetch(url)).ok) break;
    } catch {
      if (i > 150) throw new Error(`vite preview did not answer at ${url}`);
      await new Promise((r) => setTimeout(r, 200));
    }
  }
  app = await launch({ viewport: { width: 1280, height: 720 } });
  const { page } = app;
  await page.goto(url);
  await waitStatus(page, 'ready');
  await page.click(byTest('predict'));
  await waitStatus(page, 'done');
  await page.click(`${byTest('layout')} button[data-layout="grid"]`);
  await page.evaluate(() => (document.activeElement instanceof HTMLElement ? document.activeElement.blur() : undefined));
  await page.keyboard.press('Space'); // pause
  // 1.6 s into the window: 1.1 s into the prediction
  const f = await page.evaluate(() => { const h = window.__humanmac; return h.track.T - h.track.H + Math.round(1.6 * h.model.fps); });
  await page.locator(byTest('timeline')).fill(String(f));
  await page.waitForFunction((f) => window.__humanmac.drawn()?.frame === f, f);
  await page.waitForTimeout(300);
  await page.locator('#viewport').screenshot({ path: out });
  console.log(`wrote ${out}`);
  await app.close();
  app = null;
  for (const [width, height] of pages ? [[1280, 800], [390, 844]] : []) {
    app = await launch({ viewport: { width, height } });
    await app.page.goto(url);
    await waitStatus(app.page, 'ready');
    await app.page.waitForFunction(() => !document.querySelector('[data-testid="predict"]').disabled);
    await app.page.locator(byTest('predict')).dispatchEvent('click'); // (a click would scroll the panel to the button)
    await waitStatus(app.page, 'done');
    await app.page.waitForTimeout(1600);
    const file = join(pages, `page-${width}x${height}.png`);
    await app.page.screenshot({ path: file });
    console.log(`wrote ${file}`);
    await app.close();
    app = null;
  }
} finally {
  await app?.close();
  server.kill('SIGTERM');
}
