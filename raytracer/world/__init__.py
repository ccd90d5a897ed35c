"""The flattened scene: every primitive, material, light and the camera as arrays."""
