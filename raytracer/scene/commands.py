"""The scene's other commands: ``Light``, ``Camera``, ``G`` (its instances and ``TRI``), ``Render``.

Each reader takes the :class:`~raytracer.scene.parser.CommandReader`, the
command's list and (but for ``Render``) its name, and reads the sub-commands
through the reader's public methods, as a primitive kind's reader does. The
light types are numbered by the file's dialect (docs/contract.md section 1), as
each registered light kind says (:mod:`raytracer.lights.registry`), and each kind
reads its own sub-commands (an area light's side, a spot light's cone). A group's
instances place what was defined before it, moved by ``T``, ``S``, ``R`` and
``Xform``; a student's ``(TRI ...)`` in a group becomes a one-triangle mesh.

Examples
--------
>>> from raytracer.scene import parse_scene
>>> scene = parse_scene(
...     "(Light sun (type 1) (color 1 1 1)) (Camera eye (n 2))"
...     " (G g (I s sun (T 1 2)) (I e eye)) (Render g)"
... )
>>> scene.definitions["sun"].kind, scene.definitions["eye"].n
('directional', 2.0)
>>> scene.definitions["g"].instances[0].transforms[0].values  # (T x y) is (T x y 0)
(1.0, 2.0, 0.0)
"""

from __future__ import annotations

from pathlib import Path

from raytracer.core.errors import SceneError
from raytracer.lights import registry as light_kinds
from raytracer.scene.model import (
    Camera,
    Group,
    Instance,
    Light,
    Material,
    Mesh,
    Transform,
)
from raytracer.scene.parser import CommandReader, _noun
from raytracer.scene.syntax import MATERIAL, Arity, Sub
from raytracer.scene.syntax import ONE as _ONE
from raytracer.scene.syntax import RGB as _RGB
from raytracer.scene.syntax import Node as _List
from raytracer.scene.syntax import where as _where

# The sub-commands every light has; each light kind adds its own
# (raytracer.lights.registry.keys()).
_LIGHT_KEYS = {
    "type": Arity("k", 1, 1),
    "color": _RGB,
    "falloff": _ONE,
    "deaddistance": _ONE,
}
# A light brighter than this in some channel, with nothing to make it fainter
# (ambient and directional lights, or falloff 0), clips every surface it lights:
# warned about, as a material's coefficients far above 1 are.
BRIGHT_LIGHT = 10.0
_UNFALLING = ("ambient", "directional")
_CAMERA_KEYS = dict.fromkeys(("perspective", "l", "r", "b", "t", "n", "f"), _ONE)
_TRANSFORM_KEYS = {
    "T": Arity("x y z", 2, 3),
    "S": Arity("x y z", 2, 3),
    "R": Arity("deg ax ay az", 1, 4, bounded=False),
    "Xform": Arity("m00 m01 ... m33", 16, 16),
}
# Read by the course loader and ignored; any values are accepted.
_IGNORED_INSTANCE_KEYS = frozenset({"color", "lod"})
# A student's one-triangle instance inside a group:
# (TRI name (material m) (V x1 y1 z1 x2 y2 z2 x3 y3 z3)).
_TRIANGLE_KEYS = {**MATERIAL, "V": Arity("x1 y1 z1 x2 y2 z2 x3 y3 z3", 9, 9)}


def read_light(reader: CommandReader, node: _List, name: str) -> Light:
    """Read ``(Light name (type k) (color r g b) ...)``, its type in the file's dialect.

    The kind is the registered light kind with that ``(type k)`` in the dialect
    (:func:`raytracer.lights.registry.numbering`); it reads its own sub-commands,
    and every other kind says what its sub-commands do on this light.
    """
    keys = {**_LIGHT_KEYS, **light_kinds.keys()}
    subs = reader.subcommands(node.items[2:], "Light", keys)
    numbering = light_kinds.numbering(reader.dialect)
    kind = numbering[0]
    if "type" in subs:
        number = float(subs["type"].values[0])
        if number not in {float(k) for k in numbering}:
            known = [str(k) for k in numbering]
            expected = ", ".join(known[:-1]) + " or " + known[-1] if len(known) > 1 else known[0]
            raise SceneError(
                f"unknown light type {number:g} (expected {expected})",
                _where(subs["type"].tokens[0]),
            )
        # The Berkeley dialect's 2 (spot) is kept as read: what it contributes
        # is the renderer's decision.
        kind = numbering[int(number)]
    color = subs["color"].values if "color" in subs else (0.0, 0.0, 0.0)
    if min(color) < 0.0:
        reader.warn(
            f"light {name!r} has a negative colour ({' '.join(f'{c:g}' for c in color)}):"
            " it takes light away, and pixels it reaches can go below zero (clipped to"
            " black in .png, .jpg and .ppm images, kept in .npy)",
            subs["color"].where,
        )
    falloff = float(subs["falloff"].values[0]) if "falloff" in subs else 0.0
    if max(color) > BRIGHT_LIGHT and (falloff == 0.0 or kind.name in _UNFALLING):
        reader.warn(
            f"light {name!r} has the colour {' '.join(f'{c:g}' for c in color)}, far above 1,"
            " and nothing makes it fainter with distance (no falloff): every surface it"
            " lights will clip to full colour",
            subs["color"].where,
        )
    deaddistance = 0.1
    if "deaddistance" in subs:
        deaddistance = float(subs["deaddistance"].values[0])
        if deaddistance < 0.0:
            raise SceneError(
                "deaddistance must not be negative", _where(subs["deaddistance"].tokens[0])
            )
    params: tuple = ()
    for other in light_kinds.kinds():
        if other is kind:
            params = tuple(kind.read(reader, subs, name))
        elif other.stray is not None:
            other.stray(reader, subs, name, kind.name)
    return Light(
        name=name,
        kind=kind.name,
        color=(float(color[0]), float(color[1]), float(color[2])),
        falloff=falloff,
        deaddistance=deaddistance,
        where=node.open,
        params=params,
    )


def read_camera(reader: CommandReader, node: _List, name: str) -> Camera:
    """Read ``(Camera name (l x) (r x) (b x) (t x) (n x))``, the viewport at ``z = -n``."""
    subs = reader.subcommands(node.items[2:], "Camera", _CAMERA_KEYS)
    defaults = {"l": -0.33, "r": 0.33, "b": -0.33, "t": 0.33, "n": -1.0}
    # (perspective p) and (f x) are checked above but have no effect.
    values = {
        key: float(subs[key].values[0]) if key in subs else default
        for key, default in defaults.items()
    }
    check_viewport(reader, subs, values, name, node)
    if "n" in subs and values["n"] < 0:
        n = values["n"]
        reader.warn(
            f"camera {name!r} has a negative near distance (n {n:g}): its viewport, at"
            f" z = -n = {-n:g}, is behind the eye, so it looks along +z instead of -z and"
            " the image comes out mirrored left to right; n is the viewport's distance in"
            " front of the eye (the course's scenes use (n 3))",
            subs["n"].where,
        )
    return Camera(name=name, where=node.open, **values)


def check_viewport(
    reader: CommandReader, subs: dict[str, Sub], values: dict[str, float], name: str, node: _List
) -> None:
    """Refuse a viewport with no width (l = r), no height (b = t) or no depth (n = 0).

    Each would render nothing but black (every ray the same, or parallel to
    the viewport): an error at the sub-command that makes it so.
    """
    for low, high, what in (("l", "r", "width"), ("b", "t", "height")):
        if values[low] == values[high]:
            sub = subs.get(high) or subs.get(low)
            raise SceneError(
                f"camera {name!r} has a viewport of no {what}: ({low} {values[low]:g}) and"
                f" ({high} {values[high]:g}) are equal (the viewport spans l..r across and"
                " b..t up)",
                sub.where if sub is not None else node.open,
            )
    if values["n"] == 0.0:
        sub = subs.get("n")
        raise SceneError(
            f"camera {name!r} has (n 0): the viewport, at z = -n, would pass through the"
            " eye, and no ray would reach it; n is its distance from the eye",
            sub.where if sub is not None else node.open,
        )


def read_group(reader: CommandReader, node: _List, name: str) -> Group:
    """Read ``(G name (I ...) (TRI ...) ...)``; other sub-commands warn and are skipped."""
    instances: list[Instance] = []
    for item in node.items[2:]:
        sub, key = reader.sub_key(item, "G")
        if key == "TRI":
            instances.append(read_triangle(reader, sub))
            continue
        if key != "I":
            reader.warn(f"unknown sub-command {key!r} in G; skipped", sub.open)
            continue
        instance = read_instance(reader, sub, name)
        if instance is not None:
            instances.append(instance)
    return Group(name=name, instances=tuple(instances), where=node.open)


def read_triangle(reader: CommandReader, node: _List) -> Instance:
    """Read a one-triangle instance, ``(TRI name (material m) (V x1 y1 z1 ... z3))``.

    A student's form, inside a group; a second name after the first (their
    files have one, which nothing refers to) is read and ignored. The
    triangle becomes a one-triangle :class:`Mesh` (``corners``, in the group's
    frame) under a name no scene file can write, placed by an instance with
    no transforms: it renders as a mesh triangle does.
    """
    inst = reader.name_at(node, 1, "'TRI' (the triangle's name)")
    rest = node.items[2:]
    if rest and not isinstance(rest[0], _List):
        reader.name(rest[0])
        rest = rest[1:]
    subs = reader.subcommands(rest, "TRI", _TRIANGLE_KEYS)
    material = reader.material_ref(subs, "TRI", inst, node)
    if "V" not in subs:
        raise SceneError(
            f"TRI {inst!r} has no {_TRIANGLE_KEYS['V'].usage('V')}", node.close or node.open
        )
    v = [float(x) for x in subs["V"].values]
    corners = ((v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]))
    where = node.open
    # Spaces: no name in a scene file can clash with this one.
    key = f"TRI {inst} at {where.line}:{where.col}"
    reader.definitions[key] = Mesh(
        name=key, path=Path(where.file), material=material, where=where, corners=corners
    )
    return Instance(name=inst, target=key, transforms=(), where=where)


def read_instance(reader: CommandReader, node: _List, group: str) -> Instance | None:
    """Read ``(I inst target transforms...)``; None when the target is undefined."""
    inst = reader.name_at(node, 1, "'I' (the instance's name)")
    target = reader.name_at(node, 2, f"the instance name {inst!r} (what it places)")
    transforms: list[Transform] = []
    for item in node.items[3:]:
        sub, key = reader.sub_key(item, "I")
        if key in _IGNORED_INSTANCE_KEYS:
            continue
        if key not in _TRANSFORM_KEYS:
            reader.warn(f"unknown sub-command {key!r} in I; skipped", sub.open)
            continue
        transforms.append(read_transform(reader, reader.values(sub, key, _TRANSFORM_KEYS[key])))
    where = _where(node.items[2])
    definition = reader.definitions.get(target)
    if definition is None:
        # Everything must be defined before use, so this also covers a group
        # defined later and a group placing itself.
        reader.warn(f"instance {inst!r} of undefined {target!r}; skipped", where)
        return None
    if isinstance(definition, Material):
        raise SceneError(
            f"{target!r} is a material; an instance places a sphere, mesh, light, camera or group",
            where,
        )
    return Instance(name=inst, target=target, transforms=tuple(transforms), where=node.open)


def read_transform(reader: CommandReader, sub: Sub) -> Transform:
    """One transform of an instance, completed to its full form (``(T x y)``: ``z = 0``)."""
    values = tuple(float(v) for v in sub.values)
    if sub.key in ("T", "S") and len(values) == 2:
        values = (*values, 0.0 if sub.key == "T" else 1.0)
    elif sub.key == "R":
        if len(values) in (2, 3):
            reader.warn(
                "(R deg ax ay az) needs all three axis components;"
                " rotating about the z axis (0, 0, 1)",
                sub.node.open,
            )
        if len(values) < 4:
            values = (values[0], 0.0, 0.0, 1.0)
        elif values[1:] == (0.0, 0.0, 0.0):
            raise SceneError("rotation axis is zero", sub.node.open)
    return Transform(kind=sub.key, values=values, where=sub.node.open)


def read_render(reader: CommandReader, node: _List) -> None:
    """Read ``(Render name)``, which must name a group defined before it."""
    name = reader.name_at(node, 1, "'Render' (the group to render)")
    if len(node.items) > 2:
        reader.warn(
            f"too many values in (Render name): expected 1, got {len(node.items) - 1};"
            " extras ignored",
            _where(node.items[2]),
        )
    definition = reader.definitions.get(name)
    where = _where(node.items[1])
    if definition is None:
        raise SceneError(f"undefined group {name!r}", where)
    if not isinstance(definition, Group):
        raise SceneError(f"{name!r} is {_noun(definition)}, not a group (G ...)", where)
    reader.render = (name, node.open)
