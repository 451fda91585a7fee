/**
 * Shared helpers for the end-to-end tests: launch Debian's Chromium through
 * playwright-core (no browser downloads), open the app served by run.mjs
 * (HUMANMAC_E2E_URL), collect console errors and page errors.
 */
import { appendFileSync, mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

export const BASE_URL = process.env.HUMANMAC_E2E_URL ?? 'http://127.0.0.1:4173/';
export const CHROMIUM = process.env.CHROMIUM ?? '/usr/bin/chromium';
export const BASE_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'];

/** A console text that reports a Content-Security-Policy violation (Chromium's "Refused to ..." lines, or our listener's). */
export const isCspViolation = (text) => /Content Security Policy|Content-Security-Policy|^CSP violation:/i.test(text);

/**
 * Records a CSP violation: in `list`, and (unless the test expects it) in the
 * run's log, HUMANMAC_E2E_CSP_LOG, which run.mjs checks after the tests: any
 * line there fails the e2e run.
 */
function recordCsp(list, text, expected) {
  list.push(text);
  if (!expected() && process.env.HUMANMAC_E2E_CSP_LOG) appendFileSync(process.env.HUMANMAC_E2E_CSP_LOG, `${text.replace(/\s+/g, ' ').slice(0, 500)}\n`);
}

/**
 * A fresh browser profile (its own Cache Storage) with one page; `errors`
 * collects console errors and uncaught exceptions; `csp` every CSP violation
 * reported in the pages (securitypolicyviolation events) and their workers'
 * consoles. Set `app.cspExpected = true` while a test provokes one on purpose.
 * `serviceWorkers`: 'block' (default: the app runs without its service worker,
 * so page.route sees every request) or 'allow' (tests/e2e/host.test.mjs).
 */
export async function launch({ args = [], viewport = { width: 1360, height: 820 }, serviceWorkers = 'block' } = {}) {
  const dir = mkdtempSync(join(tmpdir(), 'humanmac-e2e-'));
  // launchPersistentContext is how playwright takes a --user-data-dir
  const context = await chromium.launchPersistentContext(dir, {
    executablePath: CHROMIUM,
    headless: true,
    args: [...BASE_ARGS, ...args],
    viewport,
    deviceScaleFactor: 1,
    serviceWorkers,
  });
  const errors = [];
  const csp = [];
  let app = null;
  const expected = () => app?.cspExpected === true;
  await context.addInitScript(() => {
    document.addEventListener('securitypolicyviolation', (e) => {
      console.error(`CSP violation: ${e.effectiveDirective} blocked ${e.blockedURI || 'inline'} (${e.sourceFile || document.URL}:${e.lineNumber})`);
    });
  });
  const watch = (page) => {
    page.on('console', (m) => {
      if (m.type() === 'error') errors.push(`console: ${m.text()}`);
      if (isCspViolation(m.text())) recordCsp(csp, `page: ${m.text()}`, expected);
    });
    page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
    page.on('worker', (w) => {
      if (typeof w.on !== 'function') return;
      w.on('console', (m) => {
        if (isCspViolation(m.text())) recordCsp(csp, `worker ${w.url()}: ${m.text()}`, expected);
      });
    });
  };
  context.on('page', watch);
  for (const p of context.pages()) watch(p);
  const page = context.pages()[0] ?? (await context.newPage());
  app = {
    context,
    page,
    errors,
    csp,
    cspExpected: false,
    async close() {
      await context.close().catch(() => undefined);
      rmSync(dir, { recursive: true, force: true });
    },
  };
  return app;
}

export function appUrl(query = '') {
  return new URL(query ? `./?${query}` : './', BASE_URL).href;
}

export async function waitStatus(page, statuses, timeout = 120_000) {
  const list = Array.isArray(statuses) ? statuses : [statuses];
  await page.waitForFunction((l) => l.includes(document.body.dataset.status), list, { timeout, polling: 50 });
  return page.evaluate(() => document.body.dataset.status);
}

export const byTest = (id) => `[data-testid="${id}"]`;

/** Set a <select> or <input> by test id and fire change (a closed <details> around it, the Advanced group, is opened first). */
export async function setField(page, id, value) {
  const el = page.locator(byTest(id));
  const tag = await el.evaluate((e) => {
    for (let d = e.closest('details'); d; d = d.parentElement?.closest('details')) d.open = true;
    return e.tagName;
  });
  if (tag === 'SELECT') {
    await el.selectOption(String(value));
  } else {
    await el.fill(String(value));
    await el.dispatchEvent('change');
  }
}

/** Mean and variance of a PNG's pixel luminance (decoded in the page, no image library needed). */
export async function pngStats(page, png) {
  const b64 = png.toString('base64');
  return page.evaluate(async (data) => {
    const img = new Image();
    img.src = `data:image/png;base64,${data}`;
    await img.decode();
    const c = new OffscreenCanvas(img.width, img.height);
    const g = c.getContext('2d');
    g.drawImage(img, 0, 0);
    const px = g.getImageData(0, 0, img.width, img.height).data;
    let n = 0, sum = 0, sum2 = 0;
    const colours = new Set();
    for (let i = 0; i < px.length; i += 4) {
      const y = 0.299 * px[i] + 0.587 * px[i + 1] + 0.114 * px[i + 2];
      sum += y;
      sum2 += y * y;
      n++;
      if (i % 16 === 0) colours.add((px[i] >> 4) * 256 + (px[i + 1] >> 4) * 16 + (px[i + 2] >> 4));
    }
    const mean = sum / n;
    return { width: img.width, height: img.height, mean, variance: sum2 / n - mean * mean, colours: colours.size };
  }, b64);
}

/** Where the tests save screenshots (outside the repo). */
export const SHOTS = join(tmpdir(), 'humanmac-e2e');
mkdirSync(SHOTS, { recursive: true });

/** The model the tests run on: the app's default, or `run.mjs --model <id>` (HUMANMAC_E2E_MODEL). */
export const E2E_MODEL = process.env.HUMANMAC_E2E_MODEL || null;

/** Launch Chromium, open the app and wait until the default model (or E2E_MODEL) is ready. */
export async function openReadyApp(opts) {
  const app = await launch(opts);
  await app.page.goto(appUrl(E2E_MODEL ? `model=${encodeURIComponent(E2E_MODEL)}` : ''));
  const status = await waitStatus(app.page, ['ready', 'error']);
  if (status !== 'ready') {
    await app.close();
    throw new Error(`the app did not become ready (status ${status})`);
  }
  return app;
}
