"""Ray queries against the world: the aggregate and its accelerators (BVH, light buffers)."""
