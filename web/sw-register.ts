/**
 * Registers the service worker (web/sw.ts) in the built app. On a host that
 * sends no COOP/COEP headers (GitHub Pages and most static hosts) the first
 * visit is not cross-origin isolated: once the service worker controls the
 * page, the page reloads once, and the reloaded page gets the headers from
 * the service worker (threads in WebAssembly). A page that is isolated
 * already (the headers came from the server) does not reload. At most one
 * reload per tab session: if the page is still not isolated after it (a
 * browser that does not honour the headers from a service worker), the app
 * runs single-threaded.
 */

const RELOADED = 'humanmac-sw-reloaded';

function session(op: 'get' | 'set' | 'remove'): boolean {
  try {
    if (op === 'get') return sessionStorage.getItem(RELOADED) !== null;
    if (op === 'set') sessionStorage.setItem(RELOADED, '1');
    else sessionStorage.removeItem(RELOADED);
    return true;
  } catch {
    return false; // storage disabled: never reload (no way to tell a second time)
  }
}

const within = <T>(p: Promise<T>, ms: number): Promise<T | null> => Promise.race([p, new Promise<null>((r) => setTimeout(() => r(null), ms))]);

/** Resolves true once `w` is activated, false if it became redundant (its install failed). */
function activated(w: ServiceWorker): Promise<boolean> {
  if (w.state === 'activated') return Promise.resolve(true);
  if (w.state === 'redundant') return Promise.resolve(false);
  return new Promise((resolve) => {
    w.addEventListener('statechange', () => {
      if (w.state === 'activated') resolve(true);
      else if (w.state === 'redundant') resolve(false);
    });
  });
}

export interface ServiceWorkerStart {
  /** The page is about to reload (do not start the app). */
  reloading: boolean;
  /** Ask the service worker to store the listed files it does not have yet (after the app is up). */
  complete(): void;
}

const NONE: ServiceWorkerStart = Object.freeze({ reloading: false, complete: () => undefined });

export async function startServiceWorker(baseUrl: string): Promise<ServiceWorkerStart> {
  if (!import.meta.env.PROD || !('serviceWorker' in navigator)) return NONE;
  const sw = navigator.serviceWorker;
  let registered: Promise<ServiceWorkerRegistration | null> | null = null;
  // null: e.g. service workers disabled
  const register = () => (registered ??= sw.register(new URL('sw.js', baseUrl).href, { scope: new URL('./', baseUrl).href }).catch(() => null));
  const complete = () => {
    void register().then((r) => r && within(sw.ready, 30_000)).then((r) => r?.active?.postMessage({ type: 'complete' }));
  };
  const run = { reloading: false, complete };
  if (crossOriginIsolated) {
    // isolated already (the server's headers, or this service worker's): it is registered, or updated, only
    // once the app is up (`complete`), so a first visit's start-up does not share the CPU with its install
    session('remove');
    return run;
  }
  // controlled but not isolated (the browser ignores the headers), or reloaded once already: run as is
  if (sw.controller || session('get')) return run;
  const controlled = new Promise<void>((r) => sw.addEventListener('controllerchange', () => r(), { once: true }));
  const reg = await within(register(), 10_000);
  const w = reg && (reg.installing ?? reg.waiting ?? reg.active);
  if (!reg || !w || !(await within(activated(w), 10_000))) return run;
  // activation claims the pages; one loaded with a hard reload is claimed on request
  if (!sw.controller) reg.active?.postMessage({ type: 'claim' });
  if (!sw.controller && (await within(controlled, 5_000)) === null) return run;
  if (!session('set')) return run;
  location.reload();
  return { reloading: true, complete };
}
