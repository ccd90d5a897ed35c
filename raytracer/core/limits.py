"""What the renderer accepts: the numeric range it supports, and how much a scene may ask for.

Two kinds of limit, each checked once, before the work it protects (never per ray):

* **The supported range** (docs/robustness.md, "The supported range"). Every number a
  scene file or a mesh file gives has a magnitude of at most :data:`MAX_MAGNITUDE`
  (the rotation of ``(R deg ax ay az)`` excepted: its matrix has entries in
  [-1, 1] whatever the numbers), and after instancing every world position (a
  primitive's box, a light, the eye, the viewport's corners) does too; the
  semi-axes of spheres and the camera's viewport are at least :data:`MIN_SIZE`.
  Inside that range squares and fourth powers of coordinates stay finite (the
  triangle normal squares a cross product of edges, the ellipsoid discriminant
  multiplies two squares), so no ray computation overflows; a value outside it
  is a :class:`~raytracer.core.errors.SceneError` at its ``file:line:col``.
* **Resource limits** (docs/security.md): the size of the files read
  (:data:`MAX_SCENE_BYTES`, :data:`MAX_INCLUDE_BYTES`), the objects a scene may
  expand to after instancing (:data:`DEFAULT_MAX_PRIMITIVES`, ``--max-primitives``),
  the memory of the image (:func:`check_image_size`) and the worker processes
  (:func:`usable_cores`).

Examples
--------
>>> from raytracer.core.errors import Location
>>> check_magnitude(1e49, Location("s.scd", 2, 9))
>>> check_magnitude(1e300, Location("s.scd", 2, 9))
Traceback (most recent call last):
...
raytracer.core.errors.SceneError: s.scd:2:9: number 1e+300 is outside the supported range: \
magnitudes up to 1e+50 (docs/robustness.md)
"""

from __future__ import annotations

import os

from raytracer.core.errors import Location, SceneError

# The largest magnitude of any number in a scene or mesh file and of any world
# position. Its fourth power, 1e200, leaves a margin of 1e100 for the products of
# counts, areas and error bounds (the BVH's surface-area costs multiply an area
# by a primitive count).
MAX_MAGNITUDE = 1e50
# The smallest semi-axis of a sphere and the smallest viewport side and depth of
# the camera, in world units. An ellipsoid's discriminant is about
# distance^2 / size^4 (docs/robustness.md), at most 4e300 inside the range;
# a camera smaller than this would lose its rays' directions to underflow.
MIN_SIZE = 1e-50
# The same range for float32 renders (--dtype float32), whose numbers end at
# 3.4e38 (normal ones at 1.2e-38): squares of coordinates up to 1e18 stay finite
# with a margin of 1e2 for sums and products of a few of them, and primitives
# of 1e-12 keep their inverses (1e12) and their kernels' powers of the inverse
# size in range (a lens's rounding bound overflows from ~1e-15). Outside it a
# float32 render would overflow; the scene is refused for float32 before it is
# cast (check_float32_range).
F32_MAX_MAGNITUDE = 1e18
F32_MIN_SIZE = 1e-12
# And no primitive smaller than this fraction of the scene's extent: the kernels
# work in each primitive's own frame, where the scene's coordinates are divided
# by its size, and fourth powers of those overflow float32 from a ratio of about
# 1e9 (a cylinder of 1e-10 four units from the eye does).
F32_MAX_RATIO = 1e8

# The indices of refraction a material may give (mtn in a scene, Ni in an MTL
# library), apart from 0 and below, which read as 1: the ratio eta of two of them
# is at most 1e6 and its square 1e12, far from overflow; real ones are 1 to ~4.
MIN_INDEX = 1e-3
MAX_INDEX = 1e3

# The largest scene file read, in bytes. Parsing takes about 60-130 bytes of
# memory per byte of scene text (a token, its location and its list), so this
# bounds a parse by about 0.5 GB; the course's largest scene is 32 kB.
MAX_SCENE_BYTES = 4 * 2**20
# The largest file an Include or a texture names, in bytes. An OBJ file takes
# about 25 bytes of memory per byte while it is parsed, so about 1.6 GB at most;
# the largest mesh students used is 1.5 MB.
MAX_INCLUDE_BYTES = 64 * 2**20

# The most objects (primitives, each triangle of a mesh counting, plus lights and
# cameras) a scene may expand to after instancing, unless --max-primitives says
# otherwise. The course's largest scene has 6,321; a million triangles take
# about 0.8 GB and half a minute to put in a BVH.
DEFAULT_MAX_PRIMITIVES = 1_000_000

# The most materials the MTL libraries of one scene may define together (Mtllib). Each
# takes about 2 kB while the scene is read, so 200 MB at most; a 60 MiB library of
# millions would take gigabytes. The students' largest library has a few hundred.
MAX_MATERIALS = 100_000

# What --safe allows (docs/security.md): the render settings a server may pass on
# from a submission are capped too, and every render gets a time limit unless
# --time-limit gives another.
SAFE_MAX_PIXELS = 4096 * 4096
SAFE_MAX_SPP = 64  # samples per pixel, and light samples per area light
SAFE_MAX_DEPTH = 16
SAFE_TIME_LIMIT = 600.0  # seconds

# The ranges of the command line's numbers (raytracer/cli/options.py, docs/security.md).
# A pixel's samples are traced in one tile, and an area light's samples of a point
# in one block: 2**20 of either take about 200 MB.
MAX_SIDE = 1_000_000  # pixels a side of --size; the pixels must also fit in memory
MAX_SPP = 2**20  # --spp, a 1024 x 1024 grid
MAX_LIGHT_SAMPLES = 2**20  # --light-samples
MAX_DEPTH = 1000  # --depth; 0.9**1000 is 2e-46 of a mirror's light
MAX_SEED = 2**64 - 1  # --seed: the jitter's 64-bit key
MAX_TIME_LIMIT = 1e7  # --time-limit in seconds (116 days); the interval timer's range
MAX_MEMORY_MB = 2**20  # --memory in MiB (1 TiB)
MAX_PRIMITIVES_OPTION = 10**9  # --max-primitives
MAX_FRAMES = 100_000  # the N of --frames A:B:N: over an hour at 24 frames a second
SAFE_MAX_FRAMES = 1_000  # with --safe
MIN_FPS, MAX_FPS = 0.01, 1000.0  # --fps
# A GIF keeps each frame's delay in hundredths of a second: at most 100 frames a second.
GIF_MAX_FPS = 100.0

# Bytes a pixel of the image needs while it is rendered: three float64 channels.
BYTES_PER_PIXEL = 24
# The image may take at most this share of the machine's physical memory (the
# rest is for the scene, the tiles being rendered and the encoder's copy).
IMAGE_MEMORY_SHARE = 0.5


def check_magnitude(value: float, where: Location | None, what: str = "number") -> None:
    """Raise a located error if ``|value|`` exceeds :data:`MAX_MAGNITUDE` (or is not finite).

    Parameters
    ----------
    value : float
    where : Location or None
        Where the number is written.
    what : str
        How the message names it ("number", "coordinate", ...).

    Raises
    ------
    SceneError
    """
    if not abs(value) <= MAX_MAGNITUDE:  # also catches NaN
        raise SceneError(
            f"{what} {value:g} is outside the supported range: magnitudes up to "
            f"{MAX_MAGNITUDE:g} (docs/robustness.md)",
            where,
        )


def check_float32_range(
    largest: float, smallest: float, source: str, *, scale: float = 0.0
) -> None:
    """Refuse a float32 render of a scene beyond float32's supported range.

    Parameters
    ----------
    largest : float
        The largest world coordinate, light or material value of the scene.
    smallest : float
        The size of its smallest primitive (0: none).
    source : str
        The scene's name, for the message.
    scale : float
        The largest world coordinate, against which ``smallest`` is compared
        (:data:`F32_MAX_RATIO`).

    Raises
    ------
    ValueError
        Naming the value and the fix (float64, the default).

    Examples
    --------
    >>> check_float32_range(1e20, 1.0, "far.scd")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: far.scd: --dtype float32 cannot hold this scene: its numbers reach 1e+20, ...
    """
    if not largest <= F32_MAX_MAGNITUDE:
        raise ValueError(
            f"{source}: --dtype float32 cannot hold this scene: its numbers reach {largest:.3g},"
            f" beyond the {F32_MAX_MAGNITUDE:g} float32 supports (docs/robustness.md); use"
            " float64 (the default)"
        )
    if 0 < smallest < F32_MIN_SIZE:
        raise ValueError(
            f"{source}: --dtype float32 cannot hold this scene: its smallest primitive is"
            f" {smallest:.3g} across, below the {F32_MIN_SIZE:g} float32 supports"
            " (docs/robustness.md); use float64 (the default)"
        )
    if smallest > 0 and scale > F32_MAX_RATIO * smallest:
        raise ValueError(
            f"{source}: --dtype float32 cannot hold this scene: its smallest primitive is"
            f" {smallest:.3g} across where its coordinates reach {scale:.3g}, a ratio beyond"
            f" the {F32_MAX_RATIO:g} float32 supports (docs/robustness.md); use float64 (the"
            " default)"
        )


def human_bytes(n: float) -> str:
    """A byte count as people read it.

    Examples
    --------
    >>> human_bytes(512), human_bytes(3 * 2**20), human_bytes(240e9)
    ('512 bytes', '3 MiB', '224 GiB')
    """
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            value = n / size
            return f"{value:.3g} {unit}" if value < 100 else f"{value:,.0f} {unit}"
    return f"{int(n)} bytes"


def physical_memory() -> int | None:
    """Bytes of physical memory of this machine, None where it cannot be told."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def usable_memory() -> int | None:
    """Bytes of memory this process may use: the physical memory, or less under ``ulimit -v``.

    None where neither can be told (then nothing is refused for its size).
    """
    physical = physical_memory()
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return physical
    if soft == resource.RLIM_INFINITY or soft <= 0:
        return physical
    return soft if physical is None else min(physical, soft)


def check_image_size(size: tuple[int, int], *, memory: int | None = None) -> None:
    """Refuse an image whose pixels alone would not fit in memory.

    Parameters
    ----------
    size : (int, int)
        ``(width, height)`` in pixels.
    memory : int or None
        The memory available, in bytes (None: :func:`usable_memory`, this
        machine's physical memory or the address-space limit; nothing is refused
        when that is unknown).

    Raises
    ------
    ValueError
        Naming the memory the image would need.

    Examples
    --------
    >>> check_image_size((512, 512), memory=2**30)
    >>> check_image_size((100000, 100000), memory=24 * 2**30)
    Traceback (most recent call last):
    ...
    ValueError: a 100000x100000 image needs 224 GiB for its pixels alone (24 bytes each), \
more than half of the 24 GiB of memory this process may use; choose a smaller --size
    """
    width, height = size
    need = BYTES_PER_PIXEL * width * height
    memory = usable_memory() if memory is None else memory
    if memory is not None and need > IMAGE_MEMORY_SHARE * memory:
        raise ValueError(
            f"a {width}x{height} image needs {human_bytes(need)} for its pixels alone "
            f"({BYTES_PER_PIXEL} bytes each), more than half of the {human_bytes(memory)} of "
            "memory this process may use; choose a smaller --size"
        )


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)
