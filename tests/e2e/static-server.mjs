/**
 * A plain static file server, as GitHub Pages and most static hosts serve:
 * files with their MIME type, `Cache-Control: max-age=600` and an ETag (304 on
 * a match), and no Cross-Origin-Opener-Policy / -Embedder-Policy or
 * Content-Security-Policy headers. For the tests and bench/app-load.mjs:
 * `hold` keeps matching requests waiting until `release()` (a slow model
 * download, on the server's side, so it also holds what a service worker
 * fetches); `requests` counts the requests per path.
 *
 *   node tests/e2e/static-server.mjs [dir=dist] [port=8080]
 */
import { createHash } from 'node:crypto';
import { readFileSync, statSync } from 'node:fs';
import { createServer } from 'node:http';
import { extname, join, normalize, resolve, sep } from 'node:path';
import { pathToFileURL } from 'node:url';

const TYPES = {
  '.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8', '.mjs': 'text/javascript; charset=utf-8',
  '.css': 'text/css; charset=utf-8', '.json': 'application/json; charset=utf-8', '.wasm': 'application/wasm',
  '.svg': 'image/svg+xml', '.png': 'image/png', '.onnx': 'application/octet-stream', '.bvh': 'text/plain; charset=utf-8',
};

/** Serve `dir` on 127.0.0.1:`port` (0: a free port). Resolves to { url, requests, release(), close() }. */
export function serveStatic(dir, { port = 0, hold = null } = {}) {
  const root = resolve(dir);
  const requests = new Map();
  let held = [];
  let holding = !!hold;
  const sockets = new Set();
  const etags = new Map();
  const server = createServer((req, res) => {
    const path = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    requests.set(path, (requests.get(path) ?? 0) + 1);
    const answer = () => {
      let file = normalize(join(root, path));
      if (file !== root && !file.startsWith(root + sep)) {
        res.writeHead(403).end();
        return;
      }
      try {
        if (statSync(file).isDirectory()) file = join(file, 'index.html');
        const st = statSync(file);
        const key = `${file}|${st.mtimeMs}|${st.size}`;
        let tag = etags.get(key);
        const body = tag && req.headers['if-none-match'] === tag ? null : readFileSync(file);
        if (!tag) etags.set(key, (tag = `"${createHash('sha1').update(body).digest('hex').slice(0, 16)}"`));
        const headers = { 'Content-Type': TYPES[extname(file)] ?? 'application/octet-stream', 'Cache-Control': 'max-age=600', ETag: tag };
        if (req.headers['if-none-match'] === tag) {
          res.writeHead(304, headers).end();
          return;
        }
        res.writeHead(200, { ...headers, 'Content-Length': String(body.byteLength) });
        res.end(req.method === 'HEAD' ? undefined : body);
      } catch {
        res.writeHead(404, { 'Content-Type': 'text/plain' }).end('not found');
      }
    };
    if (holding && hold(path)) held.push(answer);
    else answer();
  });
  server.on('connection', (s) => {
    sockets.add(s);
    s.on('close', () => sockets.delete(s));
  });
  return new Promise((res, rej) => {
    server.on('error', rej);
    server.listen(port, '127.0.0.1', () => {
      const url = `http://127.0.0.1:${server.address().port}/`;
      res({
        url,
        requests,
        /** Answer the held requests, and stop holding. */
        release() {
          holding = false;
          const h = held;
          held = [];
          for (const a of h) a();
        },
        /** How many requests are waiting. */
        get held() { return held.length; },
        /** Stop serving: open connections are cut (the host is gone). */
        close() {
          return new Promise((r) => {
            server.close(() => r());
            for (const s of sockets) s.destroy();
          });
        },
      });
    });
  });
}

if (import.meta.url === pathToFileURL(process.argv[1] ?? '').href) {
  const s = await serveStatic(process.argv[2] ?? 'dist', { port: Number(process.argv[3] ?? 8080) });
  console.log(`serving ${resolve(process.argv[2] ?? 'dist')} at ${s.url} (no COOP/COEP headers)`);
}
