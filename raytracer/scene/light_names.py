"""Light names against the light numbering: a file read in the wrong dialect.

The two dialects number light types differently (docs/contract.md section 1):
Stanford 0 ambient, 1 directional, 2 point, 3 area; Berkeley 0 directional,
1 point, 2 spot, 3 ambient. The dialect is chosen by the materials' keywords,
but a student may write Berkeley keywords (``ka kd ks``) and number the lights
the Stanford way, and such files name their lights by kind (``amb`` type 0,
``dir`` type 1, ``pt`` type 2). :func:`contradiction` finds that case from the
names, so that the reader can say which ``--dialect`` the file wants.

Examples
--------
>>> from raytracer.core.errors import Location
>>> at = Location("s.scd", 3, 12)
>>> lights = [("amb", 0.0, at), ("dir", 1.0, at), ("pt", 2.0, at)]
>>> contradiction(lights, "berkeley")[0][:60]
"light 'amb' is (type 0): ambient as its name says in the Sta"
>>> contradiction(lights, "stanford") is None
True
"""

from __future__ import annotations

import re

from raytracer.core.errors import Location

__all__ = ["NUMBERING", "contradiction", "kind_of_name"]

# Each dialect's light types by number.
NUMBERING = {
    "stanford": {0: "ambient", 1: "directional", 2: "point", 3: "area"},
    "berkeley": {0: "directional", 1: "point", 2: "spot", 3: "ambient"},
}
# Prefixes of a name's words that say a light's kind (lower case); other names
# say nothing.
_PREFIXES = (
    ("amb", "ambient"),
    ("dir", "directional"),
    ("point", "point"),
    ("pnt", "point"),
    ("pt", "point"),
    ("spot", "spot"),
    ("area", "area"),
)


def kind_of_name(name: str) -> str | None:
    """The light kind a name says (``"amb1"``: ambient), or None.

    A word of the name (a run of letters) that starts with a kind's prefix says
    that kind; the first such word counts.

    Examples
    --------
    >>> kind_of_name("Ambient"), kind_of_name("pt2"), kind_of_name("light_dir")
    ('ambient', 'point', 'directional')
    >>> kind_of_name("sunlt"), kind_of_name("lamp")
    (None, None)
    """
    for word in re.findall(r"[a-z]+", name.lower()):
        kind = next((kind for prefix, kind in _PREFIXES if word.startswith(prefix)), None)
        if kind is not None:
            return kind
    return None


def contradiction(
    lights: list[tuple[str, float, Location]], dialect: str
) -> tuple[str, Location] | None:
    """A warning where the light names follow the other dialect's numbering, else None.

    Parameters
    ----------
    lights : list of (name, type number, location of the number)
        The ``Light`` commands that give a ``(type k)``.
    dialect : {"stanford", "berkeley"}
        The numbering the file is read in.

    Returns
    -------
    (message, where) or None
        Only when some name agrees with the other numbering and none with the
        chosen one: names that say nothing, or mixed evidence, give None.
    """
    other = "stanford" if dialect == "berkeley" else "berkeley"
    agree = {dialect: [], other: []}
    for name, number, where in lights:
        said = kind_of_name(name)
        if said is None or number not in (0.0, 1.0, 2.0, 3.0):
            continue
        for numbering in agree:
            if NUMBERING[numbering][int(number)] == said:
                agree[numbering].append((name, int(number), where))
    if agree[dialect] or not agree[other]:
        return None
    name, number, where = agree[other][0]
    names = ", ".join(sorted({n for n, _, _ in agree[other]}))
    why = (
        "its materials use the Berkeley keywords ka kd ks ..."
        if dialect == "berkeley"
        else "its materials use the Stanford keywords ma ml ms ... only"
    )
    message = (
        f"light {name!r} is (type {number}): {NUMBERING[other][number]} as its name says in the"
        f" {other.capitalize()} numbering, but the file is read in the {dialect.capitalize()}"
        f" numbering ({why}), where type {number} is {NUMBERING[dialect][number]}; the light"
        f" names ({names}) follow the {other.capitalize()} numbering: render with"
        f" --dialect {other} if they are right"
    )
    return message, where
