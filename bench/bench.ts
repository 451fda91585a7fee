/**
 * npm run bench [-- --model public/models/<id>.json] [--configs 10x100,10x20] [--observation example|synthetic]
 *                  [--student public/models/<id>.json] [--no-browser] [--no-python] [--no-app] [--app-reps 5] [--app-settle 2000]
 *
 * Times whole predictions (one window, K samples, DDIM) in: the Python reference
 * sampler (PyTorch), Node with onnxruntime-web WASM at 1 and 2 threads, Node with
 * onnxruntime-node, and headless Chromium with onnxruntime-web WASM at 1 and 2
 * threads; prints one table with the ratios to PyTorch and the share of time spent
 * outside the network. Then the in-app rows (bench/app.ts): the built app in headless
 * Chromium, click on Predict to the samples drawn, at the app's defaults, with the
 * ratio to the sampler-only Chromium row of the same configuration. Every run predicts
 * from the app's first example clip unless --observation synthetic. --student adds a distilled
 * student's rows at its own default (K = 10, its steps and grid) in every runtime but PyTorch, with
 * their ratio to the PyTorch reference (the main model at DDIM 100) and to the teacher's default row. Not a test:
 * numbers depend on the machine and its load.
 */
import { spawnSync } from 'node:child_process';
import { existsSync, readFileSync } from 'node:fs';
import { join, resolve, basename } from 'node:path';
import { appRows, type AppRow } from './app';
import { type BenchRow, configKey, rowKey } from './common';

const ROOT = resolve(new URL('.', import.meta.url).pathname, '..');
const args = process.argv.slice(2);
const opt = (k: string) => { const i = args.indexOf(`--${k}`); return i >= 0 ? args[i + 1] : undefined; };
const flag = (k: string) => args.includes(`--${k}`);
const manPath = resolve(opt('model') ?? join(ROOT, 'public', 'models', 'h36m-web.fp16.json'));
const configs = opt('configs') ?? '';
const observation = opt('observation') === 'synthetic' ? 'synthetic' : 'example';
const rows: BenchRow[] = [];
const inApp: AppRow[] = [];

function collect(cmd: string, argv: string[], label: string, model?: string): void {
  process.stderr.write(`bench: ${label} ...\n`);
  const r = spawnSync(cmd, argv, { cwd: ROOT, encoding: 'utf8', maxBuffer: 1 << 26 });
  if (r.status !== 0) {
    process.stderr.write(`bench: ${label} failed: ${(r.stderr || r.stdout || '').trim().split('\n').slice(-3).join(' | ')}\n`);
    return;
  }
  for (const line of r.stdout.split('\n')) if (line.startsWith('{')) rows.push({ ...JSON.parse(line), ...(model ? { model } : {}) });
}

async function browser(manPath: string, configs: string, model?: string): Promise<void> {
  const { createServer } = await import('vite');
  const { chromium } = await import('playwright-core');
  const server = await createServer({ configFile: join(ROOT, 'bench', 'vite.bench.config.ts'), server: { port: 0 } });
  await server.listen();
  const addr = server.httpServer?.address();
  const port = typeof addr === 'object' && addr ? addr.port : 0;
  const exe = process.env.CHROMIUM ?? '/usr/bin/chromium';
  if (!existsSync(exe)) { process.stderr.write(`bench: no Chromium at ${exe} (apt-get install -y chromium); skipping the browser\n`); await server.close(); return; }
  const browser = await chromium.launch({
    executablePath: exe,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  try {
    for (const threads of [1, 2]) {
      process.stderr.write(`bench: chromium wasm ${threads} thread(s) ...\n`);
      const page = await browser.newPage();
      const id = basename(manPath, '.json');
      await page.goto(`http://127.0.0.1:${port}/?model=${id}&threads=${threads}&observation=${observation}${configs ? `&configs=${configs}` : ''}`);
      await page.waitForFunction(() => window.__bench?.done === true, null, { timeout: 900_000, polling: 500 });
      const res = await page.evaluate(() => window.__bench!);
      if (res.error) process.stderr.write(`bench: chromium failed: ${res.error}\n`);
      if (!res.isolated) process.stderr.write('bench: warning: page not cross-origin isolated (threads unavailable)\n');
      rows.push(...res.rows.map((r) => (model ? { ...r, model } : r)));
      await page.close();
    }
  } finally {
    await browser.close();
    await server.close();
  }
}

function table(): void {
  const runtimes = [...new Set(rows.map((r) => r.runtime))];
  const keys = [...new Set(rows.map((r) => rowKey(r)))];
  const ref = runtimes.find((r) => r.startsWith('python'));
  const pad = (s: string, n: number) => s.padStart(n);
  console.log(`\nmodel ${basename(manPath)}; one window, ${observation === 'example' ? "the app's first example clip" : 'the synthetic observation'} (rows: K x steps, DDIM unless marked); whole prediction in ms, median of 5 runs (ratio to ${ref ?? 'PyTorch'}) [share of time outside the network]`);
  console.log(pad('K x steps', 10) + runtimes.map((r) => pad(r, 30)).join(''));
  for (const k of keys) {
    let line = pad(k, 10);
    const base = rows.find((r) => r.runtime === ref && rowKey(r) === k);
    for (const rt of runtimes) {
      const r = rows.find((x) => x.runtime === rt && rowKey(x) === k);
      line += pad(r ? `${r.total_ms.toFixed(0)} (${base ? (r.total_ms / base.total_ms).toFixed(2) : '-'}x) [${(100 * r.outside_share).toFixed(1)}%]` : '-', 30);
    }
    console.log(line);
  }
  console.log('\nper-step ms:');
  for (const k of keys) {
    console.log(pad(k, 10) + runtimes.map((rt) => { const r = rows.find((x) => x.runtime === rt && rowKey(x) === k); return pad(r ? r.per_step_ms.toFixed(2) : '-', 30); }).join(''));
  }
}

/** The student's rows at its default against the reference (the main model at DDIM 100, PyTorch) and the teacher's default. */
function studentTable(student: string, studentKey: string, teacherKey: string): void {
  const refRow = rows.find((r) => r.runtime.startsWith('python') && !r.model && rowKey(r) === '10x100');
  console.log(`\nstudent ${student} (${studentKey}) against the teacher's default (${teacherKey}) and the reference (PyTorch, DDIM 100${refRow ? `: ${refRow.total_ms.toFixed(0)} ms` : ', not measured'}), ms (ratio to the reference; student / teacher)`);
  for (const rt of [...new Set(rows.filter((r) => r.model === student).map((r) => r.runtime))]) {
    const s = rows.find((r) => r.runtime === rt && r.model === student);
    const t = rows.find((r) => r.runtime === rt && !r.model && rowKey(r) === teacherKey);
    if (!s) continue;
    const vs = (x: BenchRow | undefined) => (x && refRow ? ` (${(x.total_ms / refRow.total_ms).toFixed(3)}x)` : '');
    console.log(`${rt.padStart(22)}  student ${s.total_ms.toFixed(0).padStart(5)} ms${vs(s)}  teacher ${t ? t.total_ms.toFixed(0).padStart(5) + ' ms' : '    -'}${vs(t)}${t ? `  ${(s.total_ms / t.total_ms).toFixed(2)}` : ''}`);
  }
}

/** The student's id (`--student`), whose in-app rows compare with its own sampler-only rows. */
let studentId: string | null = null;

/** The in-app rows beside the sampler-only Chromium rows of the same model and configuration. */
function appTable(): void {
  if (!inApp.length) return;
  console.log(`\nin the app (vite build + preview, headless Chromium, its default model and settings, ${inApp[0].backend} ${inApp[0].threads} thread(s)): click on Predict to the samples drawn, ms (ratio to the sampler-only Chromium row of the same configuration and threads)`);
  for (const r of inApp) {
    const k = configKey({ samples: r.K, steps: r.steps, sampler: r.sampler as BenchRow['sampler'], grid: r.grid as BenchRow['grid'] });
    const main = r.model === basename(manPath, '.json');
    const same = main || r.model === studentId;
    const base = same ? rows.find((x) => x.runtime === `chromium-wasm-${r.threads}t` && rowKey(x) === (main ? k : `${r.model} ${k}`)) : undefined;
    const ratio = base ? ` (${(r.click_to_drawn_ms / base.total_ms).toFixed(2)}x chromium-wasm-${r.threads}t ${base.total_ms.toFixed(0)} ms)`
      : same ? ' (no sampler-only row of this configuration: add it with --configs)' : ` (the app loaded ${r.model}, not ${basename(manPath, '.json')}: no ratio)`;
    console.log(`${k.padStart(10)}  ${r.click_to_drawn_ms.toFixed(0).padStart(6)} ms${ratio}; the worker's own time ${r.worker_ms.toFixed(0)} ms: ${r.which}${main ? '' : ` (${r.model})`}`);
  }
}

async function main() {
  const man = JSON.parse(readFileSync(manPath, 'utf8')) as { onnx: string };
  const onnx = join(resolve(manPath, '..'), man.onnx);
  const py = join(ROOT, '.venv', 'bin', 'python');
  if (!flag('no-python')) {
    if (existsSync(py)) collect(py, ['-m', 'export.bench_ref', '--model', onnx, '--threads', '2', '--observation', observation, ...(configs ? ['--configs', configs] : [])], 'python reference (PyTorch, 2 threads)');
    else process.stderr.write('bench: no .venv (see README); skipping the PyTorch reference\n');
  }
  const tsx = join(ROOT, 'node_modules', '.bin', 'tsx');
  for (const [rt, th] of [['web', '1'], ['web', '2'], ['node', '2']]) collect(tsx, [join('bench', 'node-run.ts'), rt, th, manPath, configs, observation], `node ${rt} ${th} thread(s)`);
  if (!flag('no-browser')) await browser(manPath, configs);
  const studentPath = opt('student');
  let student: { id: string; key: string; teacherKey: string } | null = null;
  if (studentPath) {
    const sm = JSON.parse(readFileSync(resolve(studentPath), 'utf8')) as { id: string; default_steps: number; default_grid?: string };
    const tm = JSON.parse(readFileSync(manPath, 'utf8')) as { default_steps: number; default_grid?: string };
    const grid = (g?: string) => (g && g !== 'uniform' ? g.slice(0, 3) : '');
    student = { id: sm.id, key: `10x${sm.default_steps}${grid(sm.default_grid)}`, teacherKey: `10x${tm.default_steps}${grid(tm.default_grid)}` };
    studentId = sm.id;
    for (const [rt, th] of [['web', '1'], ['web', '2'], ['node', '2']]) collect(tsx, [join('bench', 'node-run.ts'), rt, th, resolve(studentPath), student.key, observation], `student: node ${rt} ${th} thread(s)`, sm.id);
    if (!flag('no-browser')) await browser(resolve(studentPath), student.key, sm.id);
  }
  if (!flag('no-app') && !flag('no-browser')) {
    process.stderr.write('bench: the built app in Chromium (vite build + preview) ...\n');
    try {
      inApp.push(...(await appRows(ROOT, { reps: Number(opt('app-reps') ?? 5), settleMs: Number(opt('app-settle') ?? 2000) })));
    } catch (e) {
      process.stderr.write(`bench: the in-app run failed: ${e instanceof Error ? e.message : e}\n`);
    }
    if (student) {
      // the same visits with the student chosen (?model=), on the same build
      try {
        inApp.push(...(await appRows(ROOT, { build: false, query: `model=${student.id}`, reps: Number(opt('app-reps') ?? 5), settleMs: Number(opt('app-settle') ?? 2000) })));
      } catch (e) {
        process.stderr.write(`bench: the in-app run of the student failed: ${e instanceof Error ? e.message : e}\n`);
      }
    }
  }
  table();
  if (student) studentTable(student.id, student.key, student.teacherKey);
  appTable();
}

main().catch((e) => { console.error(`bench: ${e instanceof Error ? e.stack : e}`); process.exit(1); });
