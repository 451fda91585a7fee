/// <reference types="vite/client" />

/** The plain onnxruntime-web build's .wasm file name and sha256, defined by vite.config.ts. */
declare const __HUMANMAC_ORT_WASM__: { file: string; sha256: string };

declare module 'virtual:examples' {
  /** public/examples/<model-id>/*.json, listed at build time by vite.config.ts. */
  const examples: Record<string, { name: string; label: string; file: string }[]>;
  export default examples;
}
