/**
 * What the service worker (web/sw.ts) does, with the browser's caches and
 * fetch passed in (tests/unit/sw-core.test.ts runs it in Node):
 *
 * - Cross-origin isolation on any static host: every same-origin response it
 *   hands to the page gets `Cross-Origin-Opener-Policy: same-origin` and
 *   `Cross-Origin-Embedder-Policy: require-corp` (the coi-serviceworker
 *   approach); the response's other headers, a Content-Security-Policy among
 *   them, are kept.
 * - Offline after the first visit: the build's precache list (vite.config.ts:
 *   the app shell, onnxruntime's runtime, the default model, its examples and
 *   the model manifests, each with its sha256) is served from one Cache
 *   Storage cache named after the list's hash. A file is stored only when its
 *   bytes have the listed sha256, so a stale or damaged download is never
 *   kept. Files come in as the page asks for them, and `complete()` fetches
 *   the rest; a new version copies the files whose hash did not change from
 *   the previous version's cache instead of downloading them again.
 */

export interface PrecacheEntry {
  /** Path relative to the service worker's folder ('index.html', 'assets/x.js', 'models/m.onnx'). */
  url: string;
  sha256: string;
  bytes: number;
}

export interface Precache {
  /** Hash of the entries: the cache's name. */
  version: string;
  entries: PrecacheEntry[];
}

export interface SwDeps {
  caches: CacheStorage;
  fetch: (input: RequestInfo | URL, init?: RequestInit) => Promise<Response>;
  /** Absolute URL of the folder the service worker serves (its registration scope, ending in '/'). */
  scope: string;
}

export const CACHE_PREFIX = 'humanmac-app-';
/** The header a stored file carries its sha256 in (to reuse it in a later version). */
export const SHA_HEADER = 'X-Humanmac-Sha256';

export const ISOLATION_HEADERS: Readonly<Record<string, string>> = Object.freeze({
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
});

/** `res` with the isolation headers added (opaque and error responses, status 0, pass unchanged). */
export function withIsolation(res: Response): Response {
  if (res.status === 0) return res;
  const headers = new Headers(res.headers);
  for (const [k, v] of Object.entries(ISOLATION_HEADERS)) headers.set(k, v);
  return new Response(res.body, { status: res.status, statusText: res.statusText, headers });
}

export async function sha256Hex(bytes: ArrayBuffer): Promise<string> {
  const d = await crypto.subtle.digest('SHA-256', bytes);
  return Array.from(new Uint8Array(d), (b) => b.toString(16).padStart(2, '0')).join('');
}

/** Headers kept on a stored copy: its type and the host's policy; the length is the stored bytes'. */
const KEPT = ['content-type', 'content-security-policy'];

export class AppCache {
  readonly name: string;
  private byUrl = new Map<string, PrecacheEntry>();
  /** Files being fetched and stored, by absolute URL: a second request for one waits for it. */
  private inflight = new Map<string, Promise<boolean>>();

  constructor(readonly precache: Precache, private deps: SwDeps) {
    this.name = CACHE_PREFIX + precache.version;
    for (const e of precache.entries) this.byUrl.set(new URL(e.url, deps.scope).href, e);
  }

  /** The precached file a request asks for: a GET of a listed URL without a query; a navigation to the folder (any query) is index.html. */
  entryFor(req: Request): { url: string; entry: PrecacheEntry } | null {
    if (req.method !== 'GET') return null;
    const u = new URL(req.url);
    u.hash = '';
    if (req.mode === 'navigate' && (u.pathname === new URL(this.deps.scope).pathname || u.pathname.endsWith('/index.html'))) {
      u.search = '';
      if (!u.pathname.endsWith('/index.html')) u.pathname += 'index.html';
    } else if (u.search) return null;
    const entry = this.byUrl.get(u.href);
    return entry ? { url: u.href, entry } : null;
  }

  /** Install: copy the files whose sha256 is unchanged from earlier versions' caches (nothing is downloaded here). */
  async install(): Promise<number> {
    const cache = await this.deps.caches.open(this.name);
    const older: Cache[] = [];
    for (const k of await this.deps.caches.keys()) if (k.startsWith(CACHE_PREFIX) && k !== this.name) older.push(await this.deps.caches.open(k));
    if (!older.length) return 0;
    let copied = 0;
    for (const [url, e] of this.byUrl) {
      if (await cache.match(url)) continue;
      for (const c of older) {
        const hit = await c.match(url);
        if (hit && hit.headers.get(SHA_HEADER) === e.sha256) {
          await cache.put(url, hit);
          copied++;
          break;
        }
      }
    }
    return copied;
  }

  /** Activate: earlier versions' caches are deleted. */
  async activate(): Promise<string[]> {
    const gone: string[] = [];
    for (const k of await this.deps.caches.keys()) {
      if (k.startsWith(CACHE_PREFIX) && k !== this.name) {
        await this.deps.caches.delete(k);
        gone.push(k);
      }
    }
    return gone;
  }

  /** Stores `res` for `entry` if its bytes have the listed sha256; false (and nothing stored) otherwise. */
  private async store(url: string, entry: PrecacheEntry, res: Response): Promise<boolean> {
    if (!res.ok) return false;
    const bytes = await res.arrayBuffer();
    if (bytes.byteLength !== entry.bytes || (await sha256Hex(bytes)) !== entry.sha256) return false;
    const headers = new Headers();
    for (const k of KEPT) {
      const v = res.headers.get(k);
      if (v !== null) headers.set(k, v);
    }
    headers.set('Content-Length', String(bytes.byteLength));
    headers.set(SHA_HEADER, entry.sha256);
    const cache = await this.deps.caches.open(this.name);
    await cache.put(url, new Response(bytes, { status: 200, headers }));
    return true;
  }

  /**
   * The response to a request of the page or its workers: a precached file from
   * the cache, else from the network (stored on the way when it is a listed
   * file with the right bytes); isolation headers on every same-origin answer.
   * Returns null for requests the service worker leaves to the browser (other
   * origins). `keepAlive` extends the event's lifetime over the storing.
   */
  async respond(req: Request, keepAlive: (p: Promise<unknown>) => void = () => undefined): Promise<Response | null> {
    if (new URL(req.url).origin !== new URL(this.deps.scope).origin) return null;
    if (req.cache === 'only-if-cached' && req.mode !== 'same-origin') return null;
    const hit = this.entryFor(req);
    if (!hit) return withIsolation(await this.deps.fetch(req));
    const cache = await this.deps.caches.open(this.name);
    const cached = await cache.match(hit.url);
    if (cached) return withIsolation(cached);
    const pending = this.inflight.get(hit.url);
    if (pending && (await pending)) {
      const now = await cache.match(hit.url);
      if (now) return withIsolation(now);
    }
    const res = await this.deps.fetch(req.mode === 'navigate' ? hit.url : req);
    if (res.ok && !this.inflight.has(hit.url)) {
      const stored = this.store(hit.url, hit.entry, res.clone()).catch(() => false);
      this.track(hit.url, stored);
      keepAlive(stored);
    }
    return withIsolation(res);
  }

  private track(url: string, p: Promise<boolean>): void {
    this.inflight.set(url, p);
    void p.finally(() => {
      if (this.inflight.get(url) === p) this.inflight.delete(url);
    });
  }

  /** Fetch and store every listed file not stored yet; how many are stored, of how many, and the files that failed. */
  async complete(): Promise<{ cached: number; total: number; failed: string[] }> {
    const cache = await this.deps.caches.open(this.name);
    const failed: string[] = [];
    for (const [url, e] of this.byUrl) {
      if (await cache.match(url)) continue;
      let p = this.inflight.get(url);
      if (!p) {
        p = this.deps.fetch(url, { cache: 'no-cache' }).then((r) => this.store(url, e, r), () => false);
        this.track(url, p);
      }
      if (!(await p)) failed.push(e.url);
    }
    return { ...(await this.status()), failed };
  }

  /** How many listed files are stored. */
  async status(): Promise<{ version: string; cached: number; total: number }> {
    const cache = await this.deps.caches.open(this.name);
    let cached = 0;
    for (const url of this.byUrl.keys()) if (await cache.match(url)) cached++;
    return { version: this.precache.version, cached, total: this.byUrl.size };
  }
}
