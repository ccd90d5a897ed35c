"""Renders as work: tiles in processes, animation frames, and tasks on a Dask cluster."""
