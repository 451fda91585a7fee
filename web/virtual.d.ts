/// <reference types="vite/client" />

declare module 'virtual:examples' {
  /** public/examples/<model-id>/*.json, listed at build time by vite.config.ts. */
  const examples: Record<string, { name: string; label: string; file: string }[]>;
  export default examples;
}
