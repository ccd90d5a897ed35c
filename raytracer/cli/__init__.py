"""The command line, ``python -m raytracer SCENE OUT``: :func:`raytracer.cli.main.main`."""
