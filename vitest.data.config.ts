import { defineConfig } from 'vitest/config';

// Data tier: reads ../shared/data (or $HUMANMAC_DATA); run by .ci/run after the default tier.
export default defineConfig({
  test: {
    include: ['tests/data/**/*.test.ts'],
    testTimeout: 300_000,
    pool: 'forks',
  },
});
