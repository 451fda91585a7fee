/**
 * The page's side of the inference worker: typed requests, promises for
 * answers, callbacks for progress. One worker for the page's lifetime.
 */
import type { DoneOut, LoadMessage, LoadingOut, PredictMessage, PrepareMessage, ReadyOut, WorkerIn, WorkerOut } from './protocol';

export class Cancelled extends Error {
  constructor() {
    super('cancelled');
    this.name = 'Cancelled';
  }
}

interface Pending {
  resolve(d: DoneOut): void;
  reject(e: Error): void;
  onProgress?: (step: number, steps: number) => void;
}

export class Engine {
  private worker: Worker;
  private nextId = 1;
  private pending = new Map<number, Pending>();
  private loadWaiter: { resolve(r: ReadyOut): void; reject(e: Error): void; onLoading(l: LoadingOut): void } | null = null;
  /** Worker crashed or failed to start: every call fails with this. */
  private broken: string | null = null;

  constructor() {
    this.worker = new Worker(new URL('./worker.ts', import.meta.url), { type: 'module', name: 'humanmac-inference' });
    this.worker.onmessage = (e: MessageEvent<WorkerOut>) => this.receive(e.data);
    this.worker.onerror = (e) => {
      e.preventDefault();
      this.fail(`the inference worker failed: ${e.message || 'could not start it'}`);
    };
    this.worker.onmessageerror = () => this.fail('the inference worker sent a message that could not be read');
  }

  /** Let the worker start its runtime before the model is known (web/worker.ts prepare). */
  prepare(msg: Omit<PrepareMessage, 'type'>): void {
    if (!this.broken) this.send({ type: 'prepare', ...msg });
  }

  private fail(message: string): void {
    this.broken = message;
    const err = new Error(message);
    this.loadWaiter?.reject(err);
    this.loadWaiter = null;
    for (const p of this.pending.values()) p.reject(err);
    this.pending.clear();
  }

  private send(msg: WorkerIn): void {
    this.worker.postMessage(msg);
  }

  private receive(m: WorkerOut): void {
    switch (m.status) {
      case 'loading':
        this.loadWaiter?.onLoading(m);
        break;
      case 'ready':
        this.loadWaiter?.resolve(m);
        this.loadWaiter = null;
        break;
      case 'progress':
        this.pending.get(m.id)?.onProgress?.(m.step, m.steps);
        break;
      case 'done': {
        const p = this.pending.get(m.id);
        this.pending.delete(m.id);
        p?.resolve(m);
        break;
      }
      case 'cancelled': {
        const p = this.pending.get(m.id);
        this.pending.delete(m.id);
        p?.reject(new Cancelled());
        break;
      }
      case 'error':
        if (m.during === 'load') {
          this.loadWaiter?.reject(new Error(m.message));
          this.loadWaiter = null;
        } else if (m.id !== undefined) {
          const p = this.pending.get(m.id);
          this.pending.delete(m.id);
          p?.reject(new Error(m.message));
        } else {
          for (const p of this.pending.values()) p.reject(new Error(m.message));
          this.pending.clear();
        }
        break;
    }
  }

  load(msg: Omit<LoadMessage, 'type'>, onLoading: (l: LoadingOut) => void): Promise<ReadyOut> {
    if (this.broken) return Promise.reject(new Error(this.broken));
    this.loadWaiter?.reject(new Cancelled());
    return new Promise((resolve, reject) => {
      this.loadWaiter = { resolve, reject, onLoading };
      this.send({ type: 'load', ...msg });
    });
  }

  /** Runs a prediction; a running one is cancelled first. */
  predict(req: Omit<PredictMessage, 'type' | 'id'>, onProgress?: (step: number, steps: number) => void): { id: number; done: Promise<DoneOut> } {
    const id = this.nextId++;
    if (this.broken) return { id, done: Promise.reject(new Error(this.broken)) };
    for (const [pid] of this.pending) this.cancel(pid);
    const done = new Promise<DoneOut>((resolve, reject) => {
      this.pending.set(id, { resolve, reject, onProgress });
    });
    const transfer = [req.window.observed.buffer, req.window.target?.buffer, req.window.reference?.buffer].filter((b): b is ArrayBuffer => !!b);
    this.worker.postMessage({ type: 'predict', id, ...req } satisfies PredictMessage, transfer);
    return { id, done };
  }

  cancel(id: number): void {
    this.send({ type: 'cancel', id });
  }
}
