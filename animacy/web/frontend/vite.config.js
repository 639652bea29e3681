// Builds the single-page app into ../static (shipped inside the Python package).
import { defineConfig } from "vite";

export default defineConfig({
  base: "./",
  build: {
    outDir: "../static",
    emptyOutDir: true,
    chunkSizeWarningLimit: 1200,
  },
});
