import { defineConfig } from 'vitest/config';

// Default tier: runs on a fresh clone, no data files needed.
export default defineConfig({
  test: {
    include: ['tests/unit/**/*.test.ts'],
    testTimeout: 60_000,
    pool: 'forks',
  },
});
