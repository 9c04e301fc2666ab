"""The packed-buffer ABI: every array of a controller in ONE float64 buffer and ONE int64 index array.

A step kernel then takes four arrays (``buf, ints, meas, ref``) and rebuilds typed views of its
segments inside numba at no cost (:func:`seg1`, :func:`seg2`, :func:`seg3`, :func:`seg_all`).
The first :data:`N_TREE_SEGMENTS` segments hold a kinematic tree's fields (:data:`TREE_FIELDS`),
read back by :func:`flexjoint.robot.rbd.unpack_tree`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["Packed", "TREE_FIELDS", "N_TREE_SEGMENTS", "segment_ids", "seg_all", "seg1", "seg2", "seg3"]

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
    ``S_P, S_X, ... = segment_ids(SEGMENTS)`` that the entry kernels pass to :func:`seg2` & co.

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


@njit(cache=True, inline="always")
def seg1(buf, ints, k, r):
    """Segment k of a packed buffer as an (r,) view.

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    r : int
        Its length.
    """
    o = ints[1 + ints[0] + k]
    return buf[o:o + r]


@njit(cache=True, inline="always")
def seg3(buf, ints, k, a, b, c):
    """Segment k of a packed buffer as an (a, b, c) view.

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array (``[n, parent (n), offsets]``).
    k : int
        Segment number.
    a, b, c : int
        Its shape.
    """
    o = ints[1 + ints[0] + k]
    return buf[o:o + a * b * c].reshape((a, b, c))
