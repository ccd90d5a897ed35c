"""Scene files: the data model and the ``.scd`` reader.

The reader's entry points are re-exported here: :func:`load_scene` reads a file,
:func:`parse_scene` reads text.
"""

from raytracer.scene.parser import load_scene, parse_scene

__all__ = ["load_scene", "parse_scene"]
