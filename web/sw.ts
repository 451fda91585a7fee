/// <reference lib="webworker" />
/**
 * The service worker (built to dist/sw.js by vite.config.ts, which writes the
 * precache list into it; registered by web/sw-register.ts). It makes the page
 * cross-origin isolated on hosts that send no COOP/COEP headers and serves the
 * app offline after the first visit; the logic is web/sw-core.ts.
 *
 * Messages from the page: `claim` (control the pages now: a page loaded with
 * a hard reload is not controlled), `complete` (store the listed files not
 * stored yet), `status` (how many are stored); the last two answer on the
 * message's port.
 */
import { AppCache, type Precache } from './sw-core';

declare const self: ServiceWorkerGlobalScope;
/** Replaced by the build with the precache list (vite.config.ts, humanmac:sw). */
declare const __HUMANMAC_PRECACHE__: Precache;

const app = new AppCache(__HUMANMAC_PRECACHE__, { caches: self.caches, fetch: (i, init) => self.fetch(i, init), scope: self.registration.scope });

self.addEventListener('install', (e) => {
  e.waitUntil(app.install().then(() => self.skipWaiting()));
});

self.addEventListener('activate', (e) => {
  e.waitUntil(app.activate().then(() => self.clients.claim()));
});

self.addEventListener('fetch', (e) => {
  const req = e.request;
  if (new URL(req.url).origin !== self.location.origin) return;
  if (req.cache === 'only-if-cached' && req.mode !== 'same-origin') return;
  e.respondWith(app.respond(req, (p) => e.waitUntil(p)).then((r) => r ?? fetch(req)));
});

self.addEventListener('message', (e) => {
  const type = (e.data as { type?: unknown } | null)?.type;
  const port = e.ports[0];
  if (type === 'claim') e.waitUntil(self.clients.claim());
  else if (type === 'complete') e.waitUntil(app.complete().then((r) => port?.postMessage(r), (err) => port?.postMessage({ error: String(err) })));
  else if (type === 'status') e.waitUntil(app.status().then((r) => port?.postMessage(r)));
});
