"""The packed segments of each controller are stated once (compiler.packed.layout): the buffers
Packed allocates and the views the entry kernels take come from the same table."""

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.compiler.packed import N, N10, layout, layout_rows, layout_shapes, view1, view2, view3
from flexjoint.control import make_controller


def test_layout_shapes_and_views_agree():
    L = layout("T", a=(3, N), b=(N,), c=(2, N, N10), w=())
    shapes = layout_shapes(L, 4, w=(7,))
    assert shapes == [("a", (3, 4)), ("b", (4,)), ("c", (2, 4, 40)), ("w", (7,))]
    with pytest.raises(ValueError, match="segment 'w' is sized at allocation"):
        layout_shapes(L, 4)
    assert layout_rows(L, "a")[1] == 3 and layout_rows(L, "b")[1] == 1
    with pytest.raises(ValueError, match="not rows of length n"):
        layout_rows(L, "c")


@pytest.mark.parametrize("name", ["pid", "cascaded", "adaptive"])
def test_each_controllers_views_have_the_allocated_shapes(name):
    import importlib

    mod = importlib.import_module({"pid": "flexjoint.control.pid", "cascaded": "flexjoint.control.cascaded",
                                   "adaptive": "flexjoint.control.adaptive_law"}[name])
    c = make_controller(name, load_robot("miro3"))
    pk = c._pk
    view = {1: view1, 2: view2, 3: view3}
    for k, (seg, shape) in enumerate(zip(mod.LAYOUT._fields, mod.LAYOUT)):
        if shape == ():
            continue
        v = view[len(shape)].py_func(pk.buf, pk.ints, pk.index[seg], shape)
        assert v.shape == pk.views[seg].shape, seg
        assert np.shares_memory(v, pk.views[seg]) and v.ctypes.data == pk.views[seg].ctypes.data, seg
