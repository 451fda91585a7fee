/**
 * The in-app rows of `npm run bench`: the built app (vite build, then vite preview, as the e2e
 * tests serve it) in headless Chromium, timed from the click on Predict to the first WebGL draw
 * after the samples arrived, at the app's defaults (the default model, its default steps, sampler
 * and grid, 10 samples). The first prediction after the model loaded is its own row ("first");
 * then the median of `reps` more. Not a test: numbers depend on the machine and its load.
 */
import { spawn, spawnSync } from 'node:child_process';
import { createServer } from 'node:net';
import { join } from 'node:path';

export interface AppRow {
  /** 'first' (the first prediction after load) or 'median of N'. */
  which: string;
  K: number;
  steps: number;
  sampler: string;
  grid: string;
  /** Click to the first draw after the samples arrived. */
  click_to_drawn_ms: number;
  /** The worker's own time for the prediction (DoneOut.ms). */
  worker_ms: number;
  threads: number;
  backend: string;
  /** The model the app loaded (its index's default). */
  model: string;
}

function freePort(): Promise<number> {
  return new Promise((res, rej) => {
    const s = createServer();
    s.unref();
    s.on('error', rej);
    s.listen(0, '127.0.0.1', () => {
      const a = s.address();
      const port = typeof a === 'object' && a ? a.port : 0;
      s.close(() => res(port));
    });
  });
}

async function waitFor(url: string, ms = 30_000): Promise<void> {
  const end = Date.now() + ms;
  for (;;) {
    try {
      if ((await fetch(url)).ok) return;
    } catch {
      /* not up yet */
    }
    if (Date.now() > end) throw new Error(`vite preview did not answer at ${url} within ${ms / 1000} s`);
    await new Promise((r) => setTimeout(r, 200));
  }
}

/** Every WebGL draw call stamps window.__drawnAt once it is armed (window.__armAt = a time). */
const DRAW_PROBE = () => {
  const w = window as unknown as { __armAt: number; __drawnAt: number };
  w.__armAt = Infinity;
  w.__drawnAt = NaN;
  for (const C of [globalThis.WebGLRenderingContext, globalThis.WebGL2RenderingContext]) {
    if (!C) continue;
    for (const name of ['drawElements', 'drawArrays', 'drawElementsInstanced', 'drawArraysInstanced'] as const) {
      const proto = C.prototype as unknown as Record<string, (...a: unknown[]) => unknown>;
      const orig = proto[name];
      if (typeof orig !== 'function') continue;
      proto[name] = function (this: unknown, ...a: unknown[]) {
        const now = performance.now();
        if (now >= w.__armAt && !(w.__drawnAt >= w.__armAt)) w.__drawnAt = now;
        return orig.apply(this, a);
      };
    }
  }
};

type Browser = Awaited<ReturnType<typeof import('playwright-core')['chromium']['launch']>>;

/** One visit in a fresh context: load, wait `settleMs`, time the first prediction and `reps` more (their median). */
async function visit(browser: Browser, url: string, settleMs: number, reps: number): Promise<AppRow[]> {
  const context = await browser.newContext({ viewport: { width: 1360, height: 820 }, deviceScaleFactor: 1 });
  try {
    await context.addInitScript(DRAW_PROBE);
    const page = await context.newPage();
    await page.goto(url);
    await page.waitForFunction(() => ['ready', 'done', 'error'].includes(document.body.dataset.status ?? ''), null, { timeout: 300_000, polling: 100 });
    const status = await page.evaluate(() => document.body.dataset.status);
    if (status === 'error') throw new Error(`the app did not load: ${await page.evaluate(() => JSON.stringify((window as unknown as { __humanmac: { errors: unknown } }).__humanmac.errors))}`);
    // the model is in; Predict also needs the example observation the app loads beside it
    await page.waitForFunction(() => {
      const b = document.querySelector('[data-testid="predict"]') as HTMLButtonElement | null;
      return !!b && !b.disabled && (window as unknown as { __humanmac: { observation: unknown } }).__humanmac.observation != null;
    }, null, { timeout: 120_000, polling: 100 });
    // a user reads the page before clicking: the first click comes `settleMs` after Predict is enabled
    await page.waitForTimeout(settleMs);
    const rows: AppRow[] = [];
    const runs: AppRow[] = [];
    for (let r = 0; r <= reps; r++) {
      const row = await page.evaluate(async () => {
        type Hook = { lastPrediction: { samples: number; K: number; steps: number; sampler: string; grid: string; ms: number } | null; backend: { name: string; threads: number }; model: { id: string } };
        const w = window as unknown as { __humanmac: Hook; __armAt: number; __drawnAt: number };
        const h = w.__humanmac;
        const body = document.body;
        const seen = { sampling: false };
        const done = new Promise<number>((resolve, reject) => {
          setTimeout(() => reject(new Error(`no answer within 300 s (status ${body.dataset.status})`)), 300_000);
          const obs = new MutationObserver(() => {
            const st = body.dataset.status;
            if (st === 'sampling') seen.sampling = true;
            if (seen.sampling && (st === 'done' || st === 'error')) {
              obs.disconnect();
              resolve(performance.now());
            }
          });
          obs.observe(body, { attributes: true, attributeFilter: ['data-status'] });
        });
        w.__armAt = Infinity;
        const t0 = performance.now();
        (document.querySelector('[data-testid="predict"]') as HTMLButtonElement).click();
        const tDone = await done;
        if (body.dataset.status !== 'done') throw new Error(`the prediction failed: ${document.querySelector('[data-testid="predict-error"]')?.textContent}`);
        w.__armAt = tDone;
        const end = performance.now() + 5000;
        while (!(w.__drawnAt >= tDone) && performance.now() < end) await new Promise((r) => requestAnimationFrame(() => r(null)));
        const drawn = w.__drawnAt >= tDone ? w.__drawnAt : NaN;
        const p = h.lastPrediction!;
        return { K: p.K, steps: p.steps, sampler: p.sampler, grid: p.grid, click_to_drawn_ms: drawn - t0, worker_ms: p.ms, threads: h.backend.threads, backend: h.backend.name, model: h.model.id };
      });
      if (!Number.isFinite(row.click_to_drawn_ms)) throw new Error('no WebGL draw within 5 s of the samples arriving');
      if (r === 0) rows.push({ which: 'first', ...row });
      else runs.push({ which: '', ...row });
      await page.waitForTimeout(300);
    }
    if (runs.length) {
      runs.sort((a, b) => a.click_to_drawn_ms - b.click_to_drawn_ms);
      const mid = runs[Math.floor(runs.length / 2)];
      const workers = runs.map((x) => x.worker_ms).sort((a, b) => a - b);
      rows.push({ ...mid, which: `median of ${runs.length} more`, worker_ms: workers[Math.floor(workers.length / 2)] });
    }
    return rows;
  } finally {
    await context.close();
  }
}

/**
 * Build (unless `build` is false), serve, and time the app's predictions (the visits above). `query`: extra URL
 * parameters (e.g. `threads=1`). Returns the rows, or throws with one line saying what failed.
 */
export async function appRows(root: string, opts: { reps?: number; query?: string; build?: boolean; chromium?: string; settleMs?: number } = {}): Promise<AppRow[]> {
  const vite = join(root, 'node_modules', 'vite', 'bin', 'vite.js');
  if (opts.build !== false) {
    const b = spawnSync(process.execPath, [vite, 'build', '--logLevel', 'warn'], { cwd: root, encoding: 'utf8' });
    if (b.status !== 0) throw new Error(`vite build failed: ${(b.stderr || b.stdout).trim().split('\n').slice(-2).join(' | ')}`);
  }
  const port = await freePort();
  const url = `http://127.0.0.1:${port}/`;
  const server = spawn(process.execPath, [vite, 'preview', '--host', '127.0.0.1', '--port', String(port), '--strictPort'], { cwd: root, stdio: 'ignore' });
  const { chromium } = await import('playwright-core');
  const browser = await chromium.launch({
    executablePath: opts.chromium ?? process.env.CHROMIUM ?? '/usr/bin/chromium',
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  try {
    await waitFor(url);
    const rows: AppRow[] = [];
    // two visits: the first prediction clicked as soon as Predict is enabled, and clicked after
    // `settleMs` (the page's own start-up drawing done); the second visit also times `reps` more
    for (const [settle, reps] of [[0, 0], [opts.settleMs ?? 2000, opts.reps ?? 5]] as const) {
      const got = await visit(browser, `${url}${opts.query ? `?${opts.query}` : ''}`, settle, reps);
      rows.push({ ...got[0], which: settle ? `first, clicked ${settle / 1000} s after Predict is enabled` : 'first, clicked as soon as Predict is enabled' });
      rows.push(...got.slice(1));
    }
    return rows;
  } finally {
    await browser.close();
    server.kill('SIGTERM');
  }
}
