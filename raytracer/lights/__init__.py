"""Light kinds: where each light is, what it gives a shading point, and its shadow rays."""
