"""The assignment's Phong variant, one function per term (docs/contract.md section 3).

    colour = ma C A  +  sum over lights [ ml C I max(n.l, 0)  +  ms S I max(-r.u, 0)^msp ]
    S = msm C + (1 - msm) (1, 1, 1),     r = -l + 2 (l.n) n

The renderer calls exactly these functions, and so do the notebooks, so a
picture of one term is the term the renderer adds. Vectors are component-major,
shape ``(3, ...)`` (a whole batch ``(3, N)`` or an image ``(3, H, W)``), as
everywhere in the public API (:func:`raytracer.cast_rays` returns its normals so);
per-point scalars have the trailing shape ``(...)``. Every function broadcasts,
so a light's colour may be ``(3, 1)`` for the whole batch. The geometry comes
first, by position; the material's coefficients and the light's colours are
keyword-only, named as in the scene file (``ma``, ``ml``, ``ms``, ``msm``, ``msp``).

Where a light is below the horizon (``n.l <= 0``) or in shadow, the caller does
not call the per-light terms at all; the clamps below still keep every term
finite and within ``[0, coefficient x I]`` for any input (docs/robustness.md B9).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from raytracer.core import vecmath


def ambient(color: NDArray, *, ma: NDArray, ambient_light: NDArray) -> NDArray:
    """The ambient term ``ma C A``.

    Parameters
    ----------
    color : (3, ...) float
        Object colour C.
    ma : (...) float
        Ambient coefficient.
    ambient_light : (3, ...) or (3, 1) float
        A, the sum of the ambient lights' colours.

    Returns
    -------
    (3, ...) float

    Examples
    --------
    >>> c = np.array([[0.5], [1.0], [0.0]])
    >>> ambient(c, ma=np.array([0.2]), ambient_light=np.ones((3, 1))).ravel().tolist()
    [0.1, 0.2, 0.0]
    """
    return ma * color * ambient_light


def lambert(color: NDArray, cos_nl: NDArray, *, ml: NDArray, intensity: NDArray) -> NDArray:
    """The Lambertian term ``ml C I max(n.l, 0)``.

    Parameters
    ----------
    color : (3, ...) float
        Object colour C.
    cos_nl : (...) float
        ``n.l``, the cosine between the normal and the direction to the light.
    ml : (...) float
        Lambertian coefficient.
    intensity : (3, ...) float
        The light's intensity I at the point (after falloff).

    Returns
    -------
    (3, ...) float

    Examples
    --------
    >>> c, cos_nl = np.ones((3, 1)), np.array([0.5])
    >>> lambert(c, cos_nl, ml=np.array([0.5]), intensity=np.full((3, 1), 2.0))[0]
    array([0.5])
    """
    return ml * color * intensity * np.clip(cos_nl, 0.0, 1.0)


def specular_color(color: NDArray, *, msm: NDArray) -> NDArray:
    """The highlight colour ``S = msm C + (1 - msm) (1, 1, 1)``: metals tint it.

    Examples
    --------
    >>> specular_color(np.array([[1.0], [0.0], [0.0]]), msm=np.array([0.25])).ravel().tolist()
    [1.0, 0.75, 0.75]
    """
    return msm * color + (1.0 - msm)


def mirror_direction(to_light: NDArray, normal: NDArray) -> NDArray:
    """``r = -l + 2 (l.n) n``: the direction to the light mirrored about the normal.

    Examples
    --------
    >>> l = np.array([[0.6], [0.8], [0.0]])
    >>> mirror_direction(l, np.array([[0.0], [1.0], [0.0]])).ravel().round(12).tolist()
    [-0.6, 0.8, 0.0]
    """
    return 2.0 * vecmath.dot(to_light, normal) * normal - to_light


def highlight(normal: NDArray, to_light: NDArray, view: NDArray, *, msp: NDArray) -> NDArray:
    """The highlight's shape, ``max(-r.u, 0)^msp``, without colour or intensity.

    Parameters
    ----------
    normal, to_light : (3, ...) float
        Unit normal n and unit direction to the light l.
    view : (3, ...) float
        Unit ray direction u (from the eye towards the point).
    msp : (...) float
        The exponent; 0 gives 1 wherever the cosine is >= 0 (``0^0 = 1``).

    Returns
    -------
    (...) float in [0, 1]

    Notes
    -----
    The cosine is clamped to [0, 1] before the power: rounding can make it exceed
    1 slightly, and ``(1 + 4e-16)^1e9`` is not 1 (docs/robustness.md HC15).
    """
    return _lobe(-vecmath.dot(mirror_direction(to_light, normal), view), msp)


def highlight_of_cosines(
    cos_nl: NDArray, cos_lu: NDArray, cos_nu: NDArray, *, msp: NDArray
) -> NDArray:
    """:func:`highlight` from the three cosines, without forming ``r``.

    Since ``r = 2 (l.n) n - l``, ``-r.u = l.u - 2 (n.l) (n.u)``: for many light
    directions seen from one point (an area light's samples) that is one dot
    product per direction instead of a mirrored vector and a dot product.

    Parameters
    ----------
    cos_nl, cos_lu : (...) float
        ``n.l`` and ``l.u`` for each light direction l.
    cos_nu : (...) float
        ``n.u``, broadcast against them.
    msp : (...) float
        The exponent.

    Returns
    -------
    (...) float in [0, 1]

    Examples
    --------
    >>> n, l, u = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 0.8]), np.array([0.6, 0.0, -0.8])
    >>> float(highlight_of_cosines(n @ l, l @ u, n @ u, msp=np.array(1.0)).round(12))
    1.0
    """
    return _lobe(cos_lu - 2.0 * cos_nl * cos_nu, msp)


def _lobe(cosine: NDArray, msp: NDArray) -> NDArray:
    """``clip(cosine, 0, 1)^msp``: every highlight's shape from its cosine."""
    cosine = np.clip(cosine, 0.0, 1.0)
    # A huge exponent underflows to 0 off the peak: that is the right answer.
    with np.errstate(under="ignore"):
        return np.power(cosine, msp)


def specular(
    color: NDArray,
    normal: NDArray,
    to_light: NDArray,
    view: NDArray,
    *,
    ms: NDArray,
    msm: NDArray,
    msp: NDArray,
    intensity: NDArray,
) -> NDArray:
    """The specular term ``ms S I max(-r.u, 0)^msp``.

    Parameters
    ----------
    color : (3, ...) float
        Object colour C (tints the highlight by ``msm``).
    normal, to_light, view : (3, ...) float
        Unit normal n, unit direction to the light l, unit ray direction u.
    ms, msm, msp : (...) float
        Specular coefficient, metalness, exponent.
    intensity : (3, ...) float
        The light's intensity I at the point.

    Returns
    -------
    (3, ...) float

    Examples
    --------
    A highlight seen straight along the mirror direction has its full strength:

    >>> n = np.array([[0.0], [0.0], [1.0]])
    >>> term = specular(np.ones((3, 1)), n, n, -n, ms=np.array([0.5]), msm=np.array([0.0]),
    ...                 msp=np.array([50.0]), intensity=np.ones((3, 1)))
    >>> term.ravel().tolist()
    [0.5, 0.5, 0.5]
    """
    shape = highlight(normal, to_light, view, msp=msp)
    return ms * specular_color(color, msm=msm) * intensity * shape


def blinn_highlight(normal: NDArray, to_light: NDArray, view: NDArray, *, msp: NDArray) -> NDArray:
    """Blinn's highlight shape, ``max(n.h, 0)^msp`` with ``h = normalize(l - u)``.

    Not the contract's (that is :func:`highlight`): the catalogued mistake
    ``blinn-specular`` (:mod:`raytracer.integrator.mistakes`) draws with it.

    Examples
    --------
    >>> n = np.array([[0.0], [0.0], [1.0]])
    >>> float(blinn_highlight(n, n, -n, msp=np.array(8.0))[0])
    1.0
    """
    half, _ = vecmath.safe_normalize(to_light - view)
    return _lobe(vecmath.dot(normal, half), msp)


def blinn_highlight_of_cosines(
    cos_nl: NDArray, cos_lu: NDArray, cos_nu: NDArray, *, msp: NDArray
) -> NDArray:
    """:func:`blinn_highlight` from the three cosines of :func:`highlight_of_cosines`.

    ``n.h = (n.l - n.u) / |l - u|`` and ``|l - u|^2 = 2 - 2 l.u``.

    Examples
    --------
    >>> n, l, u = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 0.8]), np.array([0.6, 0.0, -0.8])
    >>> float(blinn_highlight_of_cosines(n @ l, l @ u, n @ u, msp=np.array(1.0)).round(12))
    1.0
    """
    length = np.sqrt(np.maximum(2.0 - 2.0 * cos_lu, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        cosine = np.where(length > 0, (cos_nl - cos_nu) / length, 0.0)
    return _lobe(cosine, msp)


def blinn_specular(
    color: NDArray,
    normal: NDArray,
    to_light: NDArray,
    view: NDArray,
    *,
    ms: NDArray,
    msm: NDArray,
    msp: NDArray,
    intensity: NDArray,
) -> NDArray:
    """:func:`specular` with Blinn's highlight (:func:`blinn_highlight`), not Phong's."""
    shape = blinn_highlight(normal, to_light, view, msp=msp)
    return ms * specular_color(color, msm=msm) * intensity * shape


def phong(
    color: NDArray,
    normal: NDArray,
    to_light: NDArray,
    view: NDArray,
    *,
    ma: NDArray,
    ml: NDArray,
    ms: NDArray,
    msm: NDArray,
    msp: NDArray,
    ambient_light: NDArray,
    intensity: NDArray,
) -> NDArray:
    """Ambient plus one unshadowed light: the three terms summed.

    ``n.l <= 0`` gives the ambient term alone (docs/contract.md: the light then contributes
    nothing, highlight included).

    Examples
    --------
    >>> n = np.array([[0.0], [0.0], [1.0]])
    >>> c = phong(np.ones((3, 1)), n, n, -n, ma=0.1, ml=0.5, ms=0.5, msm=0.0, msp=50.0,
    ...           ambient_light=np.ones((3, 1)), intensity=np.ones((3, 1)))
    >>> c.ravel().tolist()
    [1.1, 1.1, 1.1]
    """
    cos_nl = vecmath.dot(normal, to_light)
    lit = cos_nl > 0
    direct = lambert(color, cos_nl, ml=ml, intensity=intensity) + specular(
        color, normal, to_light, view, ms=ms, msm=msm, msp=msp, intensity=intensity
    )
    return ambient(color, ma=ma, ambient_light=ambient_light) + np.where(lit, direct, 0.0)
