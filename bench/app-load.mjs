#!/usr/bin/env node
/**
 * How fast the built app opens, in headless Chromium (not a test: it prints
 * numbers). Two hosts serve dist/: `vite preview` (COOP/COEP and CSP headers)
 * and a plain static server (tests/e2e/static-server.mjs, no such headers, as
 * GitHub Pages), each with the service worker, and `vite preview` without it
 * as the baseline. Rows:
 *
 * - cold visit -> ready: a fresh profile opens the app until the model is
 *   ready (on the static host this includes the one reload the service worker
 *   needs for isolation);
 * - warm reload -> ready: the same profile reloads (model, runtime and shell
 *   cached) once the page has been at rest for --settle ms (default 2500: its
 *   warm-up, at least 8 network calls after ready, is done; 0 reloads at once); the
 *   time from the reload's navigation start to status "ready", and to the
 *   default example on screen;
 * - link, cold profile -> samples drawn: a fresh profile opens a share link
 *   until its samples are on screen (the page's `link-samples-drawn` mark,
 *   set one frame after they were drawn), and -> model ready behind them.
 *
 * Each cell is the median of --runs runs (default 3 cold, 5 warm). The machine's
 * load average is printed with the table: these are wall-clock times.
 *
 *   npm run bench:app [-- --runs 3 --warm 5 --settle 2500 --no-build]
 */
import { spawn, spawnSync } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { createServer } from 'node:net';
import { cpus, loadavg, tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { BASE_ARGS, CHROMIUM } from '../tests/e2e/lib.mjs';
import { serveStatic } from '../tests/e2e/static-server.mjs';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..');
const argv = process.argv.slice(2);
const opt = (k, d) => (argv.includes(k) ? Number(argv[argv.indexOf(k) + 1]) : d);
const COLD = opt('--runs', 3);
const WARM = opt('--warm', 5);
const SETTLE = opt('--settle', 2500);

if (!argv.includes('--no-build')) {
  const b = spawnSync(process.execPath, [join(ROOT, 'node_modules/vite/bin/vite.js'), 'build', '--logLevel', 'warn'], { cwd: ROOT, stdio: 'inherit' });
  if (b.status !== 0) process.exit(1);
}

const freePort = () => new Promise((res) => {
  const s = createServer();
  s.listen(0, '127.0.0.1', () => {
    const { port } = s.address();
    s.close(() => res(port));
  });
});

async function startPreview() {
  const port = await freePort();
  const p = spawn(process.execPath, [join(ROOT, 'node_modules/vite/bin/vite.js'), 'preview', '--host', '127.0.0.1', '--port', String(port), '--strictPort'], { cwd: ROOT, stdio: 'ignore' });
  const url = `http://127.0.0.1:${port}/`;
  for (let i = 0; i < 150; i++) {
    try {
      if ((await fetch(url)).ok) break;
    } catch {
      /* not up yet */
    }
    await new Promise((r) => setTimeout(r, 200));
  }
  return { url, close: async () => p.kill('SIGTERM') };
}

/** Records, in every page, when body[data-status] first takes each value and when the default example shows. */
function recorder() {
  window.__load = {};
  new MutationObserver(() => {
    const s = document.body?.dataset.status;
    if (s && window.__load[s] === undefined) window.__load[s] = performance.now();
    const src = document.querySelector('[data-testid="source"]')?.value;
    if (src?.startsWith('ex:') && window.__load.example === undefined) window.__load.example = performance.now();
  }).observe(document, { subtree: true, attributes: true, childList: true, attributeFilter: ['data-status', 'value'] });
}

async function profile(sw) {
  const dir = mkdtempSync(join(tmpdir(), 'humanmac-bench-'));
  const ctx = await chromium.launchPersistentContext(dir, { executablePath: CHROMIUM, headless: true, args: BASE_ARGS, viewport: { width: 1280, height: 800 }, serviceWorkers: sw ? 'allow' : 'block' });
  await ctx.addInitScript(recorder);
  const page = ctx.pages()[0] ?? (await ctx.newPage());
  return { page, close: async () => { await ctx.close(); rmSync(dir, { recursive: true, force: true }); } };
}

const until = (page, statuses, timeout = 180_000) => page.waitForFunction((l) => l.includes(document.body.dataset.status), statuses, { timeout, polling: 20 });
/** Epoch ms of a page-clock time. */
const epoch = (page, t) => page.evaluate((t) => performance.timeOrigin + t, t);

async function coldVisit(url, sw) {
  const p = await profile(sw);
  try {
    const t0 = Date.now();
    await p.page.goto(url);
    await until(p.page, ['ready', 'error']);
    const l = await p.page.evaluate(() => window.__load);
    return { ready: (await epoch(p.page, l.ready)) - t0, prof: p };
  } catch (e) {
    await p.close();
    throw e;
  }
}

async function warmReload(page) {
  await page.waitForTimeout(SETTLE); // the page at rest (its warm-up prediction done), as a user reloads it
  await page.reload();
  await until(page, ['ready', 'error']);
  await page.waitForFunction(() => window.__load.example !== undefined, null, { timeout: 60_000, polling: 20 });
  const l = await page.evaluate(() => ({ ...window.__load, backend: window.__humanmac.backend, coi: crossOriginIsolated }));
  return { ready: l.ready, example: l.example, threads: l.backend.threads, coi: l.coi };
}

async function coldLink(link, sw) {
  const p = await profile(sw);
  try {
    const t0 = Date.now();
    await p.page.goto(link);
    await p.page.waitForFunction(() => performance.getEntriesByName('link-samples-drawn').length > 0, null, { timeout: 120_000, polling: 20 });
    const drawn = await p.page.evaluate(() => performance.timeOrigin + performance.getEntriesByName('link-samples-drawn')[0].startTime);
    await until(p.page, ['done', 'error']);
    const ready = await p.page.evaluate(() => performance.timeOrigin + window.__load.done);
    return { drawn: drawn - t0, ready: ready - t0 };
  } finally {
    await p.close();
  }
}

async function makeLink(url) {
  const p = await profile(false);
  try {
    await p.page.goto(url);
    await until(p.page, ['ready']);
    await p.page.click('[data-testid="predict"]');
    await until(p.page, ['done']);
    await p.page.click('[data-testid="share"]');
    await p.page.waitForFunction(() => document.querySelector('[data-testid="share-url"]').value.length > 0);
    return new URL(await p.page.locator('[data-testid="share-url"]').inputValue()).hash;
  } finally {
    await p.close();
  }
}

const median = (xs) => {
  const s = xs.slice().sort((a, b) => a - b);
  return s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};
const ms = (xs) => `${Math.round(median(xs))} ms`.padStart(8) + `  [${xs.map((x) => Math.round(x)).join(', ')}]`;

const load0 = loadavg();
const preview = await startPreview();
const plain = await serveStatic(join(ROOT, 'dist'));
const hash = await makeLink(preview.url);
const hosts = [
  { name: 'vite preview, service worker', url: preview.url, sw: true },
  { name: 'static host, service worker', url: plain.url, sw: true },
  { name: 'vite preview, no service worker', url: preview.url, sw: false },
];
const rows = [];
try {
  for (const h of hosts) {
    const cold = [], reload = [], example = [], drawn = [], linkReady = [];
    let info = null;
    for (let i = 0; i < COLD; i++) {
      const c = await coldVisit(h.url, h.sw);
      cold.push(c.ready);
      if (i === 0) {
        for (let j = 0; j < WARM; j++) {
          const w = await warmReload(c.prof.page);
          reload.push(w.ready);
          example.push(w.example);
          info = w;
        }
      }
      await c.prof.close();
      const l = await coldLink(h.url + hash, h.sw);
      drawn.push(l.drawn);
      linkReady.push(l.ready);
    }
    rows.push({ h, cold, reload, example, drawn, linkReady, info });
    console.log(`  ${h.name}: done (crossOriginIsolated ${info.coi}, ${info.threads} thread${info.threads > 1 ? 's' : ''})`);
  }
} finally {
  await plain.close();
  await preview.close();
}
const load1 = loadavg();
console.log(`\napp load, headless Chromium, dist/ (median [runs]; warm reloads after ${SETTLE} ms at rest); load average ${load0[0].toFixed(1)} at the start, ${load1[0].toFixed(1)} at the end (${cpus().length} cores)`);
const W = 34;
for (const r of rows) {
  console.log(`\n${r.h.name} (crossOriginIsolated ${r.info.coi}, ${r.info.threads} WASM thread${r.info.threads > 1 ? 's' : ''})`);
  console.log(`${'  cold visit -> ready'.padEnd(W)}${ms(r.cold)}`);
  console.log(`${'  warm reload -> ready'.padEnd(W)}${ms(r.reload)}`);
  console.log(`${'  warm reload -> example shown'.padEnd(W)}${ms(r.example)}`);
  console.log(`${'  link, cold -> samples drawn'.padEnd(W)}${ms(r.drawn)}`);
  console.log(`${'  link, cold -> model ready'.padEnd(W)}${ms(r.linkReady)}`);
}
