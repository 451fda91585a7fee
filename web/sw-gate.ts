/**
 * The first import of web/main.ts: registers the service worker
 * (web/sw-register.ts) before anything else of the app runs. When the page is
 * about to reload under the service worker (the first visit on a host without
 * COOP/COEP headers), this module never finishes (top-level await), so the
 * rest of the app (the 3D view, the workers, the model) does not start on a
 * page that is going away.
 */
import { startServiceWorker } from './sw-register';

const sw = await startServiceWorker(new URL(import.meta.env.BASE_URL, document.baseURI).href);
if (sw.reloading) await new Promise<never>(() => undefined);

/** Ask the service worker to store the listed files it does not have yet (once the app is up). */
export const completeOffline: () => void = sw.complete;
