"""Developer tools that measure or check the renderer; run them from the repository root."""
