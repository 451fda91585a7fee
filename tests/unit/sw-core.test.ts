/**
 * The service worker's logic (web/sw-core.ts) on Node's fetch types, with an
 * in-memory Cache Storage and a fake network (a map of files, counting the
 * requests). The service worker itself, in Chromium, is tests/e2e/host.test.mjs.
 */
import { createHash } from 'node:crypto';
import { describe, expect, it } from 'vitest';
import { AppCache, CACHE_PREFIX, type Precache, withIsolation } from '../../web/sw-core';

/** Cache Storage kept in memory: each stored response is kept as bytes and re-made on every match. */
class MemoryCache {
  store = new Map<string, { body: ArrayBuffer; status: number; headers: [string, string][] }>();
  async match(req: RequestInfo | URL): Promise<Response | undefined> {
    const e = this.store.get(key(req));
    return e ? new Response(e.body.slice(0), { status: e.status, headers: e.headers }) : undefined;
  }
  async put(req: RequestInfo | URL, res: Response): Promise<void> {
    this.store.set(key(req), { body: await res.arrayBuffer(), status: res.status, headers: [...res.headers] });
  }
}
const key = (r: RequestInfo | URL) => (typeof r === 'string' ? r : r instanceof URL ? r.href : r.url);

class MemoryCaches {
  caches = new Map<string, MemoryCache>();
  async open(name: string) {
    if (!this.caches.has(name)) this.caches.set(name, new MemoryCache());
    return this.caches.get(name)! as unknown as Cache;
  }
  async keys() {
    return [...this.caches.keys()];
  }
  async delete(name: string) {
    return this.caches.delete(name);
  }
  async has(name: string) {
    return this.caches.has(name);
  }
  async match() {
    return undefined;
  }
}

const SCOPE = 'https://user.github.io/humanmac/';
const CSP = "default-src 'self'";
const sha = (b: Uint8Array) => createHash('sha256').update(b).digest('hex');
const enc = (s: string) => new TextEncoder().encode(s);

function site(files: Record<string, string>) {
  const bytes = new Map(Object.entries(files).map(([k, v]) => [new URL(k, SCOPE).href, enc(v)]));
  const hits = new Map<string, number>();
  const fetch = async (input: RequestInfo | URL): Promise<Response> => {
    const u = new URL(key(input));
    u.search = '';
    hits.set(u.href, (hits.get(u.href) ?? 0) + 1);
    const b = bytes.get(u.href);
    if (!b) return new Response('not found', { status: 404 });
    return new Response(b.slice(), { headers: { 'Content-Type': u.pathname.endsWith('.html') ? 'text/html' : 'application/octet-stream', 'Content-Security-Policy': CSP, 'Content-Encoding': 'identity' } });
  };
  return { bytes, hits, fetch, count: (p: string) => hits.get(new URL(p, SCOPE).href) ?? 0 };
}

function precacheOf(files: Record<string, string>, version = 'v1'): Precache {
  return { version, entries: Object.entries(files).map(([url, s]) => ({ url, sha256: sha(enc(s)), bytes: enc(s).byteLength })) };
}

const FILES = { 'index.html': '<!doctype html><p>app</p>', 'assets/app-1.js': 'console.log(1)', 'models/m.onnx': 'weights'.repeat(100) };

function setup(files: Record<string, string> = FILES, served: Record<string, string> = files) {
  const net = site(served);
  const caches = new MemoryCaches();
  const app = new AppCache(precacheOf(files), { caches: caches as unknown as CacheStorage, fetch: net.fetch, scope: SCOPE });
  return { net, caches, app };
}

/** respond() and the storing it started. */
async function get(app: AppCache, url: string, init: RequestInit & { navigate?: boolean } = {}) {
  const pending: Promise<unknown>[] = [];
  const req = new Request(url, init);
  if (init.navigate) Object.defineProperty(req, 'mode', { value: 'navigate' });
  const res = await app.respond(req, (p) => pending.push(p));
  await Promise.all(pending);
  return res;
}

describe('withIsolation', () => {
  it('adds COOP and COEP and keeps the status, the type and the Content-Security-Policy', async () => {
    const r = withIsolation(new Response('x', { status: 201, statusText: 'Made', headers: { 'Content-Type': 'text/html', 'Content-Security-Policy': CSP } }));
    expect(r.headers.get('Cross-Origin-Opener-Policy')).toBe('same-origin');
    expect(r.headers.get('Cross-Origin-Embedder-Policy')).toBe('require-corp');
    expect(r.headers.get('Content-Security-Policy')).toBe(CSP);
    expect(r.headers.get('Content-Type')).toBe('text/html');
    expect([r.status, r.statusText, await r.text()]).toEqual([201, 'Made', 'x']);
  });
  it('passes an error response (status 0) unchanged', () => {
    const e = Response.error();
    expect(withIsolation(e)).toBe(e);
  });
});

describe('AppCache.respond', () => {
  it('serves a listed file from the network once, then from the cache, with the isolation headers both times', async () => {
    const { net, app } = setup();
    const first = await get(app, `${SCOPE}assets/app-1.js`);
    expect(await first!.text()).toBe(FILES['assets/app-1.js']);
    expect(first!.headers.get('Cross-Origin-Embedder-Policy')).toBe('require-corp');
    const second = await get(app, `${SCOPE}assets/app-1.js`);
    expect(await second!.text()).toBe(FILES['assets/app-1.js']);
    expect(second!.headers.get('Cross-Origin-Opener-Policy')).toBe('same-origin');
    expect(second!.headers.get('Content-Security-Policy')).toBe(CSP);
    expect(second!.headers.get('Content-Length')).toBe(String(FILES['assets/app-1.js'].length));
    expect(second!.headers.get('Content-Encoding')).toBeNull();
    expect(net.count('assets/app-1.js')).toBe(1);
  });

  it('maps a navigation to the folder (with a query) to index.html, and serves it offline after', async () => {
    const { net, app } = setup();
    const a = await get(app, `${SCOPE}?model=h36m-web#s=abc`, { navigate: true });
    expect(await a!.text()).toBe(FILES['index.html']);
    net.bytes.clear(); // the host is gone
    const b = await get(app, `${SCOPE}?other=1`, { navigate: true });
    expect(b!.status).toBe(200);
    expect(await b!.text()).toBe(FILES['index.html']);
    expect(b!.headers.get('Cross-Origin-Opener-Policy')).toBe('same-origin');
    expect(net.count('index.html')).toBe(1);
  });

  it('never stores bytes that do not match the listed sha256 (a stale or damaged file)', async () => {
    const { net, app } = setup(FILES, { ...FILES, 'assets/app-1.js': 'console.log(2)' });
    const r = await get(app, `${SCOPE}assets/app-1.js`);
    expect(await r!.text()).toBe('console.log(2)'); // the page still gets what the host has
    await get(app, `${SCOPE}assets/app-1.js`);
    expect(net.count('assets/app-1.js')).toBe(2);
    expect((await app.status()).cached).toBe(0);
  });

  it('passes unlisted files and listed files with a query to the network, with the headers, without storing them', async () => {
    const { net, app } = setup(FILES, { ...FILES, 'other.json': '{}' });
    for (let i = 0; i < 2; i++) {
      const r = await get(app, `${SCOPE}other.json`);
      expect(r!.headers.get('Cross-Origin-Embedder-Policy')).toBe('require-corp');
      await get(app, `${SCOPE}assets/app-1.js?v=2`);
    }
    expect(net.count('other.json')).toBe(2);
    expect(net.count('assets/app-1.js')).toBe(2);
    expect((await app.status()).cached).toBe(0);
    expect(await get(app, 'https://elsewhere.example/x.js')).toBeNull();
    const post = await get(app, `${SCOPE}assets/app-1.js`, { method: 'POST', body: 'x' });
    expect(post!.status).toBe(200);
    expect((await app.status()).cached).toBe(0);
  });
});

describe('AppCache.complete, install, activate', () => {
  it('complete() stores every listed file, and names the ones the host does not have', async () => {
    const { app } = setup({ ...FILES, 'gone.json': '[]' }, FILES);
    const r = await app.complete();
    expect(r).toMatchObject({ cached: 3, total: 4, failed: ['gone.json'] });
  });

  it('one download when the page and complete() ask for the same file at once', async () => {
    const { net, app } = setup();
    const [page] = await Promise.all([get(app, `${SCOPE}models/m.onnx`), app.complete()]);
    expect(await page!.text()).toBe(FILES['models/m.onnx']);
    expect(net.count('models/m.onnx')).toBe(1);
    expect((await app.status()).cached).toBe(3);
  });

  it('a new version copies the unchanged files from the old cache, downloads only the changed one, and drops the old cache', async () => {
    const { net, caches, app } = setup();
    await app.complete();
    expect(net.count('models/m.onnx')).toBe(1);
    const next = { ...FILES, 'assets/app-1.js': 'console.log("v2")' };
    const net2 = site(next);
    const v2 = new AppCache(precacheOf(next, 'v2'), { caches: caches as unknown as CacheStorage, fetch: net2.fetch, scope: SCOPE });
    expect(await v2.install()).toBe(2); // index.html and the model
    expect(await v2.activate()).toEqual([`${CACHE_PREFIX}v1`]);
    expect(await caches.keys()).toEqual([`${CACHE_PREFIX}v2`]);
    expect((await v2.status()).cached).toBe(2);
    const js = await get(v2, `${SCOPE}assets/app-1.js`);
    expect(await js!.text()).toBe('console.log("v2")');
    await get(v2, `${SCOPE}models/m.onnx`);
    expect(net2.count('models/m.onnx')).toBe(0);
    expect(net2.count('assets/app-1.js')).toBe(1);
  });
});
