"""The two ways flexjoint compiles a hot-path function: :func:`kernel` and :func:`allocating`.

numba counts references to every array a compiled function holds: an argument taken into a
local, a view (``x[2 * n : 3 * n]``), a field of a ``Tree`` — each an atomic increment and
decrement through the runtime (``NRT_incref`` / ``NRT_decref``, a call each). In a 3 kHz loop
that calls the plant, the sensors and the controller through a few dozen small functions, with
the ``Tree``'s eight arrays passed to most of them, that was ~30 % of a simulation's time
(``perf`` on a C2 run: 14.9 % in ``NRT_incref``, 14.7 % in ``NRT_decref``).

A **kernel** only reads and writes arrays it is given and allocates nothing, so it needs no
reference counts: it is compiled with numba's runtime off (``_nrt=False``). The numbers are the
same to the last bit; only the bookkeeping goes. numba refuses, at compile time, a kernel that
allocates (``np.empty``, an array expression, a ``.copy()``) or returns a new array.

The rules a kernel keeps (``tests/test_kernels.py`` checks them):

- it returns no array, not even one of its arguments (a caller that counts references would
  release it once more than it took it — a use after free);
- every compiled function it calls is a kernel too, or ``inline="always"`` (inlined into the
  kernel's own code before it is compiled), or :func:`allocating`. A plain ``@njit`` function
  called from a kernel would inherit the kernel's "runtime off" (numba's flag inheritance) the
  first time it is compiled, and every later caller would get that version too.

An **allocating** function is one a kernel calls that needs the runtime (an array it makes and
frees itself, LAPACK's ``eigh``): compiled with the runtime on explicitly, so that nothing is
inherited. It returns no array either (its caller would never release it).
"""

from __future__ import annotations

from numba import njit

from .warmup import claim_compiles

__all__ = ["kernel", "allocating", "KERNELS", "ALLOCATING"]

#: every kernel / allocating dispatcher, for the checks of ``tests/test_kernels.py``
KERNELS: list = []
ALLOCATING: list = []


def _compiler(nrt: bool, registry: list):
    def decorate(fn=None, **options):
        options.setdefault("cache", True)

        def wrap(f):
            d = njit(_nrt=nrt, **options)(f)
            if options["cache"]:
                claim_compiles(d)  # processes share a cold compile (compiler/warmup.py)
            registry.append(d)
            return d

        return wrap(fn) if fn is not None else wrap

    return decorate


#: ``@kernel`` / ``@kernel(**njit_options)``: ``@njit(cache=True)`` without reference counting
kernel = _compiler(False, KERNELS)
#: ``@allocating``: ``@njit(cache=True)`` with the runtime on, for a function a kernel calls
allocating = _compiler(True, ALLOCATING)
