#!/usr/bin/env node
/**
 * End-to-end runner: builds the app (vite build), serves dist/ with
 * `vite preview` on a free localhost port, runs the tests with node:test
 * against it, stops the server, exits non-zero on failure.
 *
 *   node tests/e2e/run.mjs              app tests (tests/e2e/*.test.mjs except data)
 *   node tests/e2e/run.mjs --data       data tier: a real CMU BVH (tests/e2e/data.test.mjs)
 *   node tests/e2e/run.mjs --all        both
 *   options: --no-build (reuse dist/), --only <substring> (test files whose name contains it),
 *            --model <id> (the tests open the app on that model, ?model=<id>, instead of the default;
 *            e.g. --only modes --model <a distilled student> measures its switch and control)
 * Any Content-Security-Policy violation reported in a page or worker during the
 * run (lib.mjs logs them to HUMANMAC_E2E_CSP_LOG) fails the run, even when
 * every test passed.
 */
import { spawn, spawnSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, readdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { createServer } from 'node:net';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const HERE = join(ROOT, 'tests', 'e2e');
const VITE = join(ROOT, 'node_modules', 'vite', 'bin', 'vite.js');
const argv = process.argv.slice(2);
const flag = (f) => argv.includes(f);
const only = argv.includes('--only') ? argv[argv.indexOf('--only') + 1] : null;
const model = argv.includes('--model') ? argv[argv.indexOf('--model') + 1] : null;

function freePort() {
  return new Promise((res, rej) => {
    const s = createServer();
    s.unref();
    s.on('error', rej);
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => res(port));
    });
  });
}

async function waitForServer(url, ms = 30_000) {
  const end = Date.now() + ms;
  for (;;) {
    try {
      const r = await fetch(url);
      if (r.ok) return;
    } catch {
      /* not up yet */
    }
    if (Date.now() > end) throw new Error(`vite preview did not answer at ${url} within ${ms / 1000} s`);
    await new Promise((r) => setTimeout(r, 200));
  }
}

const files = readdirSync(HERE)
  .filter((f) => f.endsWith('.test.mjs'))
  .filter((f) => (flag('--all') ? true : flag('--data') ? f === 'data.test.mjs' : f !== 'data.test.mjs'))
  .filter((f) => !only || f.includes(only))
  .sort()
  .map((f) => join(HERE, f));
if (!files.length) {
  console.error('no test files selected');
  process.exit(2);
}

if (!flag('--no-build')) {
  console.log('e2e: vite build');
  const b = spawnSync(process.execPath, [VITE, 'build', '--logLevel', 'warn'], { cwd: ROOT, stdio: 'inherit' });
  if (b.status !== 0) {
    console.error('e2e: the build failed');
    process.exit(1);
  }
}

const port = await freePort();
const url = `http://127.0.0.1:${port}/`;
const server = spawn(process.execPath, [VITE, 'preview', '--host', '127.0.0.1', '--port', String(port), '--strictPort'], { cwd: ROOT, stdio: ['ignore', 'pipe', 'pipe'] });
let serverLog = '';
server.stdout.on('data', (d) => (serverLog += d));
server.stderr.on('data', (d) => (serverLog += d));
const stop = () => {
  if (server.exitCode === null) server.kill('SIGTERM');
};
process.on('SIGINT', () => {
  stop();
  process.exit(130);
});

let code = 1;
const cspDir = mkdtempSync(join(tmpdir(), 'humanmac-csp-'));
const cspLog = join(cspDir, 'violations.log');
try {
  await waitForServer(url);
  console.log(`e2e: vite preview at ${url}; ${files.length} test file(s)`);
  const t = spawn(process.execPath, ['--test', '--test-concurrency=1', '--test-reporter=spec', ...files], {
    cwd: ROOT,
    stdio: ['ignore', 'pipe', 'inherit'],
    env: { ...process.env, HUMANMAC_E2E_URL: url, HUMANMAC_E2E_CSP_LOG: cspLog, ...(model ? { HUMANMAC_E2E_MODEL: model } : {}) },
  });
  let out = '';
  t.stdout.on('data', (d) => {
    out += d;
    process.stdout.write(d);
  });
  code = await new Promise((r) => t.on('close', (c) => r(c ?? 1)));
  const num = (re) => Number((out.match(re) ?? [])[1] ?? 0);
  const passed = num(/ℹ pass (\d+)/), failed = num(/ℹ fail (\d+)/), skipped = num(/ℹ skipped (\d+)/);
  console.log(`${passed} passed, ${failed} failed${skipped ? `, ${skipped} skipped` : ''}`);
  if (failed && code === 0) code = 1;
  const violations = existsSync(cspLog) ? readFileSync(cspLog, 'utf8').split('\n').filter(Boolean) : [];
  if (violations.length) {
    console.error(`e2e: FAILED: ${violations.length} Content-Security-Policy violation(s) during the run:`);
    for (const v of violations.slice(0, 20)) console.error(`  ${v}`);
    code = 1;
  } else console.log('e2e: no Content-Security-Policy violations reported');
} catch (e) {
  console.error(`e2e: ${e.message}`);
  if (serverLog) console.error(serverLog);
} finally {
  stop();
  rmSync(cspDir, { recursive: true, force: true });
}
process.exit(code);
