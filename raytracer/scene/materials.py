"""The ``Material`` command: its keywords in both dialects, its texture, its warnings.

``(Material name (color r g b) (ma x) (ml x) (ms x) ...)``, docs/contract.md
section 1. Either dialect's keywords are read (``ka kd ks ...`` stand for
``ma ml ms ...``, and a student's ``md`` for ``ml``); the light numbering they
imply is decided before any command is read (the parser's pass 2). A
coefficient far outside [0, 1] is read, and warned about with what it does to
the pixels; students' bump maps are read past, with one warning per file.
``(texture "file.png")`` names an image, looked up as a mesh is
(docs/textures.md). The materials of ``.mtl`` files are :mod:`raytracer.scene.mtl`'s.

Examples
--------
>>> from raytracer.scene import parse_scene
>>> scene = parse_scene("(Material m (color 1 1 1) (kd .5) (ks .25)) (G g) (Render g)")
>>> m = scene.definitions["m"]
>>> m.ml, m.ms, m.mr  # kd is ml, ks is ms; mr defaults to ms
(0.5, 0.25, 0.25)
"""

from __future__ import annotations

from pathlib import Path

from raytracer.core.errors import SceneError
from raytracer.core.limits import MAX_INDEX, MIN_INDEX
from raytracer.scene.model import Material
from raytracer.scene.parser import _BERKELEY, _STANFORD, CommandReader, _head
from raytracer.scene.syntax import ONE as _ONE
from raytracer.scene.syntax import RGB as _RGB
from raytracer.scene.syntax import Arity, Sub
from raytracer.scene.syntax import Item as _Item
from raytracer.scene.syntax import Node as _List
from raytracer.scene.syntax import where as _where

# What a material's keywords may be written as: the Berkeley ones, and a
# student's "md" (diffuse) for ml. Either dialect reads them all.
_MATERIAL_ALIASES = {**_BERKELEY, "md": "ml"}
# Material keys of students' renderers that this one does not render, with the
# feature each names: read past, and warned about once per file.
_UNRENDERED_MATERIAL_KEYS = {
    "TextureBumpMap": "bump mapping from an image",
    "PerlinBumpMap": "bump mapping from Perlin noise",
}
# Coefficients are fractions of the light: beyond this, or below 0, a value is
# far enough out of [0, 1] to be a slip (ms 1000), and it is warned about.
COEFFICIENT_LIMIT = 10.0
# What a coefficient far above 1 does to the pixels (msp is an exponent and mtn
# an index of refraction: neither is a fraction).
_TOO_BIG = {
    "ma": "its ambient term is {v:g} times the ambient light: it will clip to full colour"
    " wherever that light reaches",
    "ml": "its diffuse term is up to {v:g} times each light: its lit side will clip to full colour",
    "ms": "its highlights are up to {v:g} times each light: they will clip to white wherever"
    " it is lit",
    "mr": "each reflection in it is {v:g} times what it mirrors: reflections will clip to white",
    "mt": "what shows through it is {v:g} times as bright: it will clip to white",
}
_MATERIAL_KEYS = {
    "color": _RGB,
    **{key: _ONE for key in sorted(_STANFORD)},
    # An image whose colour replaces C at each hit (docs/textures.md).
    "texture": Arity('"file.png"', 1, 1, file=True),
}


def read_material(reader: CommandReader, node: _List, name: str) -> Material:
    """Read ``(Material name (key values...)...)``; the defaults are 0 (``mr``: ``ms``)."""
    items = unrendered(reader, node.items[2:], "Material", _UNRENDERED_MATERIAL_KEYS)
    subs = reader.subcommands(items, "Material", _MATERIAL_KEYS, _MATERIAL_ALIASES)
    for key in _TOO_BIG:
        if key in subs:
            derived_mr = key == "ms" and "mr" not in subs
            check_coefficient(reader, subs[key], name, derived_mr=derived_mr)
    if "color" in subs:
        check_color(reader, subs["color"], f"material {name!r}", "C")

    def get(key: str, default: float) -> float:
        return float(subs[key].values[0]) if key in subs else default

    if "msp" in subs and get("msp", 0.0) < 0.0:
        sub = subs["msp"]
        raise SceneError(f"{sub.key} must not be negative", _where(sub.tokens[0]))
    if "mtn" in subs and get("mtn", 0.0) > 0 and not MIN_INDEX <= get("mtn", 0.0) <= MAX_INDEX:
        sub = subs["mtn"]
        raise SceneError(
            f"({sub.key} {get('mtn', 0.0):g}): an index of refraction must be in"
            f" {MIN_INDEX:g}..{MAX_INDEX:g}, or 0 and below, which read as 1 (glass is about 1.5)",
            _where(sub.tokens[0]),
        )
    color = subs["color"].values if "color" in subs else (0.0, 0.0, 0.0)
    ms = get("ms", 0.0)
    return Material(
        name=name,
        color=(float(color[0]), float(color[1]), float(color[2])),
        ma=get("ma", 0.0),
        ml=get("ml", 0.0),
        ms=ms,
        msp=get("msp", 0.0),
        msm=get("msm", 0.0),
        # The course framework derived the mirror coefficient from ms.
        mr=get("mr", ms),
        mt=get("mt", 0.0),
        mtn=get("mtn", 0.0),
        where=node.open,
        texture=texture_path(reader, subs.get("texture")),
        texture_where=subs["texture"].where if "texture" in subs else None,
    )


def texture_path(reader: CommandReader, sub: Sub | None) -> Path | None:
    """The image file of ``(texture "file.png")``, resolved like a mesh's (None: none)."""
    if sub is None:
        return None
    return reader.resolve(str(sub.values[0]), sub.where, what="texture")


def unrendered(
    reader: CommandReader, items: list[_Item], command: str, table: dict[str, str]
) -> list[_Item]:
    """``items`` without the sub-commands of ``table`` (key: the feature it names).

    Those are students' extensions this renderer does not draw; each key is
    warned about once per file, at its first use, whatever its values.
    """
    kept = []
    for item in items:
        key = _head(item) if isinstance(item, _List) and item.items else None
        if key not in table:
            kept.append(item)
            continue
        if key not in reader.noted:
            reader.noted.add(key)
            reader.warn(
                f"{key} ({table[key]}) is not rendered: materials that use it shade as"
                f" smooth surfaces; skipped in {command} here and wherever else it is used",
                item.open,
            )
    return kept


def check_color(reader: CommandReader, sub: Sub, owner: str, role: str) -> None:
    """Warn once about a colour with a channel far outside [0, 1] (below 0, above 10).

    ``owner`` names whose colour it is (``"material 'm'"``), ``role`` what it is
    in the shading formula (``"C"``).
    """
    values = [float(v) for v in sub.values]
    far = next((v for v in values if not 0.0 <= v <= COEFFICIENT_LIMIT), None)
    if far is None:
        return
    effect = (
        "where it is lit, pixels clip to full colour"
        if far > 0
        else "a negative channel takes light away: pixels go darker and clip at black"
    )
    reader.warn(
        f"({sub.key} {' '.join(f'{v:g}' for v in values)}) of {owner} is far outside 0..1"
        f" (the colour {role} is the fraction of the light each channel passes on): {effect}",
        sub.where,
    )


def check_coefficient(
    reader: CommandReader, sub: Sub, material: str, *, derived_mr: bool = False
) -> None:
    """Warn once about a coefficient far outside [0, 1], saying what its pixels will do.

    ``derived_mr`` says that ``mr`` defaults to this value (``ms`` without ``mr``).
    """
    value = float(sub.values[0])
    if 0.0 <= value <= COEFFICIENT_LIMIT:
        return
    key = _MATERIAL_ALIASES.get(sub.key, sub.key)
    if value > COEFFICIENT_LIMIT:
        effect = _TOO_BIG[key].format(v=value)
        if derived_mr:
            effect += f", and mr, which defaults to {sub.key}, makes reflections clip too"
    else:
        effect = (
            "a negative coefficient takes light away: where it acts, pixels go darker"
            " and clip at black"
        )
    reader.warn(
        f"({sub.key} {value:g}) in material {material!r} is far outside 0..1 (a"
        f" coefficient is a fraction of the light): {effect}",
        sub.where,
    )
