import { copyFileSync, mkdirSync, statSync } from 'node:fs';
import { createRequire } from 'node:module';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';
import react from '@vitejs/plugin-react';
import { defaultClientConditions, type Plugin } from 'vite';
import { defineConfig } from 'vitest/config';

// Cross-origin isolation, so that onnxruntime-web can use threads (SharedArrayBuffer). `amd serve`
// sends the same headers for the built app.
const isolation = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
};

// onnxruntime-web's `/wasm` runtime, served as plain files from /ort/ (gen/ortRuntime.ts sets wasmPaths):
// when Vite bundles the .wasm asset itself, numThreads > 1 hangs in the built app because the thread
// workers import the app's main chunk (FACTS.md section 3). Copied on every dev/build start, skipped when
// the copy is already up to date; web/public/ort/ is gitignored.
const ORT_FILES = ['ort-wasm-simd-threaded.mjs', 'ort-wasm-simd-threaded.wasm'];

function copyOrtRuntime(): Plugin {
  return {
    name: 'copy-onnxruntime-web-runtime',
    configResolved(config) {
      const require = createRequire(import.meta.url);
      const dist = dirname(require.resolve('onnxruntime-web/ort-wasm-simd-threaded.wasm'));
      const target = join(config.publicDir || fileURLToPath(new URL('public', import.meta.url)), 'ort');
      mkdirSync(target, { recursive: true });
      for (const name of ORT_FILES) {
        const from = join(dist, name);
        const to = join(target, name);
        const src = statSync(from);
        const dst = statSync(to, { throwIfNoEntry: false });
        if (dst?.size !== src.size || dst.mtimeMs < src.mtimeMs) copyFileSync(from, to);
      }
    },
  };
}

// The backend (`amd serve`, port 8000) answers /api and /models; the dev server forwards them.
const backend = { target: 'http://127.0.0.1:8000', changeOrigin: false };

export default defineConfig({
  plugins: [react(), copyOrtRuntime()],
  server: { headers: isolation, proxy: { '/api': backend, '/models': backend } },
  preview: { headers: isolation, proxy: { '/api': backend, '/models': backend } },
  // onnxruntime-web's build that loads its runtime from wasmPaths (/ort/) instead of also bundling the
  // 15 MB .wasm as an asset nobody fetches.
  resolve: { conditions: ['onnxruntime-web-use-extern-wasm', ...defaultClientConditions] },
  // The worker's dependencies, pre-bundled at dev start: found later, they make the dev server reload the page.
  optimizeDeps: { include: ['onnxruntime-web/wasm', '@huggingface/tokenizers'] },
  // The generation worker is an ES module: onnxruntime-web imports its runtime (/ort/*.mjs) dynamically.
  worker: { format: 'es' },
  build: {
    outDir: 'dist',
    emptyOutDir: true,
    // three.js alone minifies to ~560 kB: it and React get chunks of their own, cached across releases.
    chunkSizeWarningLimit: 600,
    rolldownOptions: {
      output: {
        codeSplitting: {
          groups: [
            { name: 'three', test: /node_modules[\\/]three[\\/]/ },
            { name: 'react', test: /node_modules[\\/](react|react-dom|scheduler)[\\/]/ },
          ],
        },
      },
    },
  },
  test: {
    include: ['src/**/*.test.ts'],
    environment: 'node',
    // The onnxruntime and corpus tests share two cores with the rest of npm test; 5 s is too tight there.
    testTimeout: 60_000,
  },
});
