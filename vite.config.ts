/**
 * Vite config for the HumanMAC web app (index.html + web/).
 *
 * - Cross-origin isolation (COOP/COEP) on the dev and preview servers, so
 *   onnxruntime-web's WASM backend can use threads (SharedArrayBuffer).
 * - onnxruntime-web's .mjs/.wasm runtime files are served from
 *   node_modules/onnxruntime-web/dist under <base>ort/ in dev and copied there
 *   in the build (the worker sets ort.env.wasm.wasmPaths to that folder).
 * - `virtual:examples` lists public/examples/<model-id>/*.json at build time, so
 *   new example files need no index to be kept by hand.
 * - The built app carries a strict Content-Security-Policy (CSP below), as a
 *   <meta> in dist/index.html (so any static host serves it) and as a header
 *   from `vite preview`. The dev server has none: Vite's dev client injects
 *   inline styles and scripts.
 * - The service worker web/sw.ts is built to dist/sw.js with the precache list
 *   written into it (`precacheList`: the emitted bundle, onnxruntime's files,
 *   the manifests, the default model of public/models/index.json and its
 *   examples, each with its sha256; the list's hash names its cache).
 */
import { createHash } from 'node:crypto';
import { createReadStream, existsSync, readFileSync, readdirSync, statSync } from 'node:fs';
import { join, relative, resolve } from 'node:path';
import { type Plugin, defineConfig } from 'vite';

const ROOT = import.meta.dirname;
const ORT_DIST = resolve(ROOT, 'node_modules/onnxruntime-web/dist');
/** The runtime files of onnxruntime-web's two builds the worker imports: the plain WebAssembly one (ort.wasm.min.mjs:
 * ort-wasm-simd-threaded.*) and the WebGPU one (ort.webgpu.min.mjs: ort-wasm-simd-threaded.asyncify.*). */
const ORT_FILES = /^ort-wasm-simd-threaded(\.asyncify)?\.(mjs|wasm)$/;

const isolation = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
  'Cross-Origin-Resource-Policy': 'same-origin',
};

/**
 * The built app's Content-Security-Policy. Only this origin's files run: no
 * inline scripts or styles (styles come from the CSS file; element.style set
 * from script is CSSOM, which CSP allows); 'wasm-unsafe-eval' lets
 * onnxruntime-web compile its WebAssembly; its worker and the app's workers are
 * same-origin module scripts (worker-src 'self'), blob: is not needed. Images:
 * the favicon file, and data: (the e2e decodes screenshots in the page from
 * data: URLs; data: images cannot run code). form-action/base-uri/object-src none; frame-ancestors
 * is not allowed in a <meta> CSP (a header only).
 */
export const CSP = [
  "default-src 'self'",
  "script-src 'self' 'wasm-unsafe-eval'",
  "worker-src 'self'",
  "style-src 'self'",
  "img-src 'self' data:",
  "connect-src 'self'",
  "object-src 'none'",
  "base-uri 'none'",
  "form-action 'none'",
].join('; ');

function contentSecurityPolicy(): Plugin {
  return {
    name: 'humanmac:csp',
    apply: 'build',
    transformIndexHtml: {
      order: 'post',
      handler: (html) => {
        const out = html.replace(/(<meta charset="[^"]*" \/>)/i, `$1\n    <meta http-equiv="Content-Security-Policy" content="${CSP}" />`);
        if (out === html) throw new Error('csp: index.html has no <meta charset> to put the policy after');
        if (/<script(?![^>]*\bsrc=)[^>]*>/i.test(out) || /\sstyle="/i.test(out) || /<style[\s>]/i.test(out)) throw new Error('csp: index.html has an inline script or style, which the policy blocks');
        return out;
      },
    },
  };
}

function ortRuntime(): Plugin {
  let base = '/';
  return {
    name: 'humanmac:ort-runtime',
    configResolved(c) {
      base = c.base;
    },
    configureServer(server) {
      const prefix = `${base.startsWith('/') ? base : '/'}ort/`;
      server.middlewares.use((req, res, next) => {
        const url = (req.url ?? '').split('?')[0];
        if (!url.startsWith(prefix)) return next();
        const name = url.slice(prefix.length);
        if (!ORT_FILES.test(name)) return next();
        const file = join(ORT_DIST, name);
        res.setHeader('Content-Type', name.endsWith('.wasm') ? 'application/wasm' : 'text/javascript');
        res.setHeader('Content-Length', String(statSync(file).size));
        for (const [k, v] of Object.entries(isolation)) res.setHeader(k, v);
        createReadStream(file).pipe(res);
      });
    },
    generateBundle() {
      for (const name of readdirSync(ORT_DIST)) {
        if (ORT_FILES.test(name)) this.emitFile({ type: 'asset', fileName: `ort/${name}`, source: readFileSync(join(ORT_DIST, name)) });
      }
    },
  };
}

function examplesIndex(): Plugin {
  const id = 'virtual:examples';
  const resolved = '\0' + id;
  return {
    name: 'humanmac:examples',
    resolveId: (s) => (s === id ? resolved : undefined),
    configureServer(server) {
      // new or removed example files: rebuild the list and reload the page
      const onChange = (file: string) => {
        if (!file.replace(/\\/g, '/').includes('/public/examples/')) return;
        const mod = server.moduleGraph.getModuleById(resolved);
        if (mod) server.moduleGraph.invalidateModule(mod);
        server.ws.send({ type: 'full-reload' });
      };
      server.watcher.on('add', onChange);
      server.watcher.on('unlink', onChange);
      server.watcher.on('change', (f) => f.endsWith('index.json') && onChange(f));
    },
    load(s) {
      if (s !== resolved) return;
      const dir = resolve(ROOT, 'public/examples');
      const index: Record<string, { name: string; label: string; file: string }[]> = {};
      if (existsSync(dir)) {
        for (const model of readdirSync(dir).sort()) {
          const md = join(dir, model);
          if (!statSync(md).isDirectory()) continue;
          // <model>/index.json (written by src/cli/examples.ts, npm run examples) gives order and labels; else every *.json
          let listed: { file: string; label?: string }[] | null = null;
          try {
            const ix = JSON.parse(readFileSync(join(md, 'index.json'), 'utf8')) as { examples?: { file?: unknown; label?: unknown }[] };
            if (Array.isArray(ix.examples)) {
              listed = ix.examples
                .filter((e) => typeof e.file === 'string' && existsSync(join(md, e.file as string)))
                .map((e) => ({ file: e.file as string, label: typeof e.label === 'string' ? e.label : undefined }));
            }
          } catch {
            listed = null;
          }
          const files: { file: string; label?: string }[] = listed ?? readdirSync(md).filter((f) => f.endsWith('.json') && f !== 'index.json').sort().map((file) => ({ file }));
          index[model] = files.map(({ file, label }) => {
            const name = file.replace(/\.json$/, '');
            return { name, label: label ?? name, file: `examples/${model}/${file}` };
          });
        }
      }
      return `export default ${JSON.stringify(index)};`;
    },
  };
}

interface PrecacheEntry {
  url: string;
  sha256: string;
  bytes: number;
}

const sha256 = (b: Uint8Array | string) => createHash('sha256').update(b).digest('hex');

function filesUnder(dir: string): string[] {
  if (!existsSync(dir)) return [];
  return readdirSync(dir, { withFileTypes: true }).flatMap((d) => (d.isDirectory() ? filesUnder(join(dir, d.name)) : d.isFile() ? [join(dir, d.name)] : []));
}

/**
 * The files the service worker keeps for offline use: everything the build
 * emitted (`emitted`: path -> bytes; the service worker itself excluded), and
 * from `publicDir` its top-level files (the favicon), the model index and
 * every manifest it lists, the default model's .onnx and the default model's
 * examples (examples/<id>/ and examples/<variant_of>/). Other models' .onnx
 * files are not in it (they are cached by the inference worker when used).
 */
export function precacheList(emitted: Map<string, Uint8Array>, publicDir: string): { version: string; entries: PrecacheEntry[] } {
  const files = new Map(emitted);
  const add = (abs: string) => files.set(relative(publicDir, abs).split('\\').join('/'), readFileSync(abs));
  for (const d of readdirSync(publicDir, { withFileTypes: true })) if (d.isFile()) add(join(publicDir, d.name));
  const models = join(publicDir, 'models');
  const indexFile = join(models, 'index.json');
  if (existsSync(indexFile)) {
    add(indexFile);
    const index = JSON.parse(readFileSync(indexFile, 'utf8')) as { models: { id: string; manifest: string; default?: boolean }[] };
    const def = index.models.find((m) => m.default) ?? index.models[0];
    for (const e of index.models) {
      const file = join(models, e.manifest);
      add(file);
      if (e !== def) continue;
      const man = JSON.parse(readFileSync(file, 'utf8')) as { id: string; onnx: string; variant_of?: string };
      add(join(models, man.onnx));
      for (const id of new Set([man.id, man.variant_of].filter((x): x is string => !!x))) filesUnder(join(publicDir, 'examples', id)).forEach(add);
    }
  }
  const entries = [...files].filter(([url]) => url !== 'sw.js' && !url.endsWith('.map')).sort(([a], [b]) => (a < b ? -1 : a > b ? 1 : 0)).map(([url, b]) => ({ url, sha256: sha256(b), bytes: b.byteLength }));
  return { version: sha256(JSON.stringify(entries)).slice(0, 16), entries };
}

/** dist/sw.js from web/sw.ts, its `__HUMANMAC_PRECACHE__` replaced by the precache list of this build. */
function serviceWorker(): Plugin {
  let publicDir = '';
  const placeholder = '__HUMANMAC_PRECACHE__';
  return {
    name: 'humanmac:sw',
    apply: 'build',
    enforce: 'post',
    configResolved(c) {
      publicDir = c.publicDir;
    },
    buildStart() {
      this.emitFile({ type: 'chunk', id: resolve(ROOT, 'web/sw.ts'), fileName: 'sw.js' });
    },
    generateBundle: {
      order: 'post',
      handler(_opts, bundle) {
        const sw = bundle['sw.js'];
        if (!sw || sw.type !== 'chunk') throw new Error('sw: the build has no sw.js chunk');
        if (sw.imports.length || sw.dynamicImports.length || sw.exports.length) throw new Error(`sw: sw.js must be one classic script (imports ${sw.imports.join(', ')}; exports ${sw.exports.join(', ')})`);
        const emitted = new Map<string, Uint8Array>();
        for (const [name, f] of Object.entries(bundle)) {
          if (name === 'sw.js') continue;
          emitted.set(name, f.type === 'chunk' ? Buffer.from(f.code) : typeof f.source === 'string' ? Buffer.from(f.source) : f.source);
        }
        if (!emitted.has('index.html')) throw new Error('sw: index.html is not in the bundle yet');
        const list = precacheList(emitted, publicDir);
        const n = sw.code.split(placeholder).length - 1;
        if (n !== 1) throw new Error(`sw: expected one ${placeholder} in sw.js, found ${n}`);
        sw.code = sw.code.replace(placeholder, JSON.stringify(list));
      },
    },
  };
}

/** The plain WebAssembly build's .wasm (what the worker reads from the app cache itself, web/worker.ts) and its sha256. */
const ORT_WASM = 'ort-wasm-simd-threaded.wasm';
const ORT_WASM_SHA256 = createHash('sha256').update(readFileSync(join(ORT_DIST, ORT_WASM))).digest('hex');

export default defineConfig({
  root: ROOT,
  define: { __HUMANMAC_ORT_WASM__: JSON.stringify({ file: ORT_WASM, sha256: ORT_WASM_SHA256 }) },
  base: './',
  publicDir: 'public',
  plugins: [ortRuntime(), examplesIndex(), contentSecurityPolicy(), serviceWorker()],
  resolve: {
    // the builds without the embedded loader: they load ort-wasm-*.mjs/.wasm from
    // env.wasm.wasmPaths only, so no .wasm is emitted a second time
    alias: [
      { find: /^onnxruntime-web\/webgpu$/, replacement: join(ORT_DIST, 'ort.webgpu.min.mjs') },
      { find: /^onnxruntime-web\/wasm$/, replacement: join(ORT_DIST, 'ort.wasm.min.mjs') },
    ],
  },
  optimizeDeps: { exclude: ['onnxruntime-web'] },
  worker: { format: 'es' },
  server: { headers: isolation },
  preview: { headers: { ...isolation, 'Content-Security-Policy': CSP } },
  build: {
    target: 'es2022',
    outDir: 'dist',
    emptyOutDir: true,
    chunkSizeWarningLimit: 2000,
    assetsInlineLimit: 0,
  },
});
