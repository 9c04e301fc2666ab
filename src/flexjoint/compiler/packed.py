"""The packed-buffer ABI: every array of a controller in ONE float64 buffer and ONE int64 index array.

A step kernel then takes four arrays (``buf, ints, meas, ref``) and rebuilds typed views of its
segments inside numba at no cost (:func:`view1`, :func:`view2`, :func:`view3`, :func:`seg_all`,
:func:`seg2`).
The first :data:`N_TREE_SEGMENTS` segments hold a kinematic tree's fields (:data:`TREE_FIELDS`),
read back by :func:`flexjoint.robot.rbd.unpack_tree`.

A controller states its segments and their shapes once, in a :func:`layout` table: the shapes
:class:`Packed` allocates come from it (:func:`layout_shapes`), and so do the views its entry
kernel takes (:func:`view1`, :func:`view2`, :func:`view3` read a shape of the table, a numba
compile-time constant).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

__all__ = ["Packed", "TREE_FIELDS", "N_TREE_SEGMENTS", "segment_ids", "seg_all", "seg2", "layout",
           "layout_shapes", "layout_rows", "N", "N10", "view1", "view2", "view3"]

#: in a :func:`layout` shape: the number of joints n, and 10 n (the rigid-body parameters π)
N, N10 = -1, -10

#: Tree fields stored (as float64) at the start of every packed buffer, segments 0..6.
TREE_FIELDS = ("R0", "p0", "axis", "mass", "com", "Ic", "gravity")
N_TREE_SEGMENTS = len(TREE_FIELDS)


class Packed:
    """All arrays of a controller in ONE contiguous float64 buffer (+ one int64 index array).

    Why: numba's dispatcher unboxes every array argument on each call (~0.2–0.3 µs each; the
    8-array ``Tree`` alone costs ~3 µs), which is most of the 15 µs budget of a step. With the
    tree and every parameter/state/work array packed, a step kernel takes 4 arrays
    (``buf, ints, meas, ref``) and rebuilds typed views inside numba at no cost.

    Layout: ``ints = [n, parent (n), offset of segment 0, 1, ...]``; segments 0–6 are the tree
    fields (:data:`TREE_FIELDS`), then the controller's segments in the order given. ``views``
    maps each segment name to a view of ``buf`` with its natural shape (write into it, never
    rebind it).

    Parameters
    ----------
    tree : Tree
        The kinematic tree stored first (:data:`TREE_FIELDS`).
    segments : sequence of (str, tuple)
        The controller's segments: name and shape, in order.
    """

    def __init__(self, tree, segments):
        n = int(tree.mass.shape[0])
        shapes = [(f, np.shape(getattr(tree, f))) for f in TREE_FIELDS] + list(segments)
        sizes = [int(np.prod(s)) for _, s in shapes]
        offs = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.buf = np.zeros(int(offs[-1]))
        self.ints = np.concatenate([[n], np.asarray(tree.parent, np.int64), offs[:-1]]).astype(np.int64)
        self.views = {}
        for (name, shape), o, s in zip(shapes, offs[:-1], sizes):
            self.views[name] = self.buf[o:o + s].reshape(shape)
        for f in TREE_FIELDS:
            self.views[f][...] = getattr(tree, f)
        self.index = {name: k for k, (name, _) in enumerate(shapes)}


def segment_ids(names) -> range:
    """Segment numbers of a controller's packed segments ``names`` (in the order given to
    :class:`Packed`, after the tree's :data:`N_TREE_SEGMENTS`): module constants such as
    ``S_P, S_X, ... = segment_ids(SEGMENTS)`` that the entry kernels pass to :func:`view2` & co.

    Parameters
    ----------
    names : sequence of str
        The controller's segment names.
    """
    return range(N_TREE_SEGMENTS, N_TREE_SEGMENTS + len(names))


@njit(cache=True, inline="always")
def seg_all(buf, ints, k):
    """Segment k of a packed buffer, whole, as a 1-D view (not the last segment).

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    """
    b = 1 + ints[0] + k
    return buf[ints[b]:ints[b + 1]]


@njit(cache=True, inline="always")
def seg2(buf, ints, k, r, c):
    """Segment k of a packed buffer as an (r, c) view.

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    r, c : int
        Its shape.
    """
    o = ints[1 + ints[0] + k]
    return buf[o:o + r * c].reshape((r, c))


def layout(name: str, **segments):
    """A controller's packed segments after the tree, in order, with their shapes: one table.

    A shape's entries are numbers, :data:`N` (n joints) or :data:`N10` (10 n); ``()`` marks a
    segment the controller sizes when it allocates (a work buffer, the delay predictor), which
    the kernel reads whole (:func:`seg_all`). Returns a namedtuple of the shapes: a compile-time
    constant in numba, so an entry kernel takes its views as ``view2(buf, ints, S_P, LAYOUT.P)``.

    Parameters
    ----------
    name : str
        Name of the namedtuple type (e.g. ``"PIDLayout"``).
    **segments : tuple
        Segment name -> shape, in the buffer's order.
    """
    return namedtuple(name, tuple(segments))(*(tuple(v) for v in segments.values()))


def _dims(shape, n: int) -> tuple:
    return tuple(int(d) if d >= 0 else -int(d) * n for d in shape)


def layout_shapes(table, n: int, **sized) -> list:
    """``[(name, shape)]`` of a :func:`layout` table for ``n`` joints, as :class:`Packed` takes them.

    Parameters
    ----------
    table : namedtuple
        The layout.
    n : int
        Number of joints.
    **sized : tuple
        The shapes of the segments the table leaves to the allocation (``()`` in the table).
    """
    out = []
    for name, shape in zip(table._fields, table):
        if shape == ():
            if name not in sized:
                raise ValueError(f"layout {type(table).__name__}: segment {name!r} is sized at allocation; give its shape")
            out.append((name, tuple(sized[name])))
        else:
            out.append((name, _dims(shape, n)))
    return out


def layout_rows(table, name: str) -> tuple[int, int]:
    """``(segment number, rows)`` of segment ``name`` read as rows of length n: a ``(rows, N)``
    shape, or ``(N,)`` as one row.

    Parameters
    ----------
    table : namedtuple
        The layout.
    name : str
        The segment.
    """
    shape = getattr(table, name)
    k = N_TREE_SEGMENTS + table._fields.index(name)
    if shape == (N,):
        return k, 1
    if len(shape) != 2 or shape[1] != N or shape[0] < 0:
        raise ValueError(f"segment {name!r} of {type(table).__name__} is not rows of length n: {shape}")
    return k, int(shape[0])


@njit(cache=True, inline="always")
def _dim(d, n):
    return d if d >= 0 else -d * n


@njit(cache=True, inline="always")
def view1(buf, ints, k, shape):
    """Segment k of a packed buffer as a 1-D view of its :func:`layout` shape.

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    shape : tuple of int
        Its shape in the layout (entries :data:`N`, :data:`N10` scale with n).
    """
    n = ints[0]
    o = ints[1 + n + k]
    return buf[o:o + _dim(shape[0], n)]


@njit(cache=True, inline="always")
def view2(buf, ints, k, shape):
    """Segment k of a packed buffer as a 2-D view of its :func:`layout` shape.

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    shape : tuple of int
        Its shape in the layout.
    """
    n = ints[0]
    o = ints[1 + n + k]
    r = _dim(shape[0], n)
    c = _dim(shape[1], n)
    return buf[o:o + r * c].reshape((r, c))


@njit(cache=True, inline="always")
def view3(buf, ints, k, shape):
    """Segment k of a packed buffer as a 3-D view of its :func:`layout` shape.

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    shape : tuple of int
        Its shape in the layout.
    """
    n = ints[0]
    o = ints[1 + n + k]
    a = _dim(shape[0], n)
    b = _dim(shape[1], n)
    c = _dim(shape[2], n)
    return buf[o:o + a * b * c].reshape((a, b, c))
