"""Closed triangle meshes built in the tests: an octahedron and its subdivisions."""

from itertools import product

import numpy as np


def octahedron():
    """Vertices (+-1, 0, 0), (0, +-1, 0), (0, 0, +-1) and 8 faces, wound outward."""
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    faces = []
    for a, b, c in product((0, 1), (2, 3), (4, 5)):
        f = [a, b, c]
        if np.dot(np.cross(v[b] - v[a], v[c] - v[a]), v[a] + v[b] + v[c]) < 0:
            f = [a, c, b]
        faces.append(f)
    return v, np.array(faces)


def subdivide(v, faces, levels, *, project):
    """Split every face into four; midpoints are shared, so the mesh stays closed.

    With ``project``, the vertices are pushed onto the unit sphere afterwards.
    """
    v = [tuple(p) for p in v]
    index = {p: i for i, p in enumerate(v)}

    def mid(i, j):
        p = tuple((np.array(v[i]) + np.array(v[j])) / 2)
        if p not in index:
            index[p] = len(v)
            v.append(p)
        return index[p]

    for _ in range(levels):
        out = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            out += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        faces = np.array(out)
    v = np.array(v)
    if project:
        v = v / np.linalg.norm(v, axis=1, keepdims=True)
    return v, np.asarray(faces)


def sphere_mesh(levels=3):
    """An octahedron split ``levels`` times and pushed onto the unit sphere: closed."""
    return subdivide(*octahedron(), levels, project=True)
