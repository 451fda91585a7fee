/** Serves bench/browser with the models and onnxruntime-web's WASM files, cross-origin isolated. */
import { defineConfig, type Plugin } from 'vite';
import { createReadStream, existsSync } from 'node:fs';
import { join, resolve } from 'node:path';

const HERE = new URL('.', import.meta.url).pathname;
const ORT_DIST = resolve(HERE, '..', 'node_modules', 'onnxruntime-web', 'dist');

const headers = { 'Cross-Origin-Opener-Policy': 'same-origin', 'Cross-Origin-Embedder-Policy': 'require-corp' };

function serveOrt(): Plugin {
  return {
    name: 'bench-serve-ort',
    configureServer(server) {
      if (process.env.BENCH_LOG) server.middlewares.use((req, _res, next) => { console.log('REQ', req.url); next(); });
      server.middlewares.use('/ort/', (req, res, next) => {
        const f = join(ORT_DIST, (req.url ?? '').split('?')[0]);
        if (!f.startsWith(ORT_DIST) || !existsSync(f)) return next();
        res.setHeader('Content-Type', f.endsWith('.wasm') ? 'application/wasm' : 'text/javascript');
        // workers must be served cross-origin isolated too, or they get no SharedArrayBuffer
        for (const [k, v] of Object.entries(headers)) res.setHeader(k, v);
        createReadStream(f).pipe(res);
      });
    },
  };
}


export default defineConfig({
  root: resolve(HERE, 'browser'),
  publicDir: resolve(HERE, '..', 'public'),
  plugins: [serveOrt()],
  server: { headers, host: '127.0.0.1' },
  optimizeDeps: { exclude: ['onnxruntime-web'] },
  logLevel: 'warn',
});
