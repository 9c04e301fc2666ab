"""A packed-buffer controller's entry points, made from its step by one factory.

A controller keeps every array in one packed buffer (:class:`flexjoint.compiler.packed.Packed`)
and has one kernel ``entry0(buf, ints, meas, ref)`` that unpacks its segments and runs one step.
:func:`packed_entry_points` makes from it

- ``entry(buf, ints, meas, ref)``: the step with the delay predictor of :mod:`.delay` when the
  controller declares a delay (the prediction of the measurement, then the step, then the record
  of the command and of τ̂_f the predictor needs), else the step alone — what ``Controller.step``
  calls;
- ``compiled(t, meas, ref, u, state)``: the kernel of the compiled loop
  (:class:`flexjoint.compiler.runner.CompiledStep`): ``entry`` on the packed state, the command
  copied into ``u``.

Both are copies of one template each (:func:`flexjoint.compiler.runner.bound_copy`), filed under
the controller's module so that numba caches them there.
"""

from __future__ import annotations

from numba import njit

from ..compiler.packed import layout_rows, seg2
from ..compiler.runner import bound_copy
from . import delay as DL

__all__ = ["packed_entry_points"]


def _entry_template(buf, ints, meas, ref):
    dp = DL.predictor_segment(buf, ints)
    if dp[0] == 0.0:
        entry0(buf, ints, meas, ref)  # noqa: F821 - bound per copy
    else:
        n = ints[0]
        entry0(buf, ints, DL.predict(dp, n, meas, ref), ref)  # noqa: F821
        DL.record(dp, n, seg2(buf, ints, S_U, U_ROWS, n)[U_ROW], seg2(buf, ints, S_I, I_ROWS, n)[TF_ROW])  # noqa: F821


def _entry_template_raw(buf, ints, meas, ref):
    dp = DL.predictor_segment(buf, ints)
    if dp[0] == 0.0:
        entry0(buf, ints, meas, ref, meas)  # noqa: F821 - bound per copy
    else:
        n = ints[0]
        entry0(buf, ints, DL.predict(dp, n, meas, ref), ref, meas)  # noqa: F821
        DL.record(dp, n, seg2(buf, ints, S_U, U_ROWS, n)[U_ROW], seg2(buf, ints, S_I, I_ROWS, n)[TF_ROW])  # noqa: F821


def _compiled_template(t, meas, ref, u, state):
    buf, ints, uv = state
    entry(buf, ints, meas, ref)  # noqa: F821 - bound per copy
    for i in range(u.shape[0]):
        u[i] = uv[i]


def packed_entry_points(entry0, prefix: str, table, *, u: tuple, tau_f_hat: tuple, raw: bool = False):
    """``(entry, compiled)`` of a packed-buffer controller whose step kernel is ``entry0``.

    Parameters
    ----------
    entry0 : numba dispatcher
        ``entry0(buf, ints, meas, ref)``: one step on the packed buffer (a module-level kernel).
    prefix : str
        Name prefix of the two functions in ``entry0``'s module (``"_pid"``: ``_pid_entry``,
        ``_pid_compiled``); assign them to those module names.
    table : namedtuple
        The controller's segments and shapes (:func:`flexjoint.compiler.packed.layout`).
    u, tau_f_hat : tuple of (str, int)
        ``(segment, row)``: where the command and τ̂_f are, as row ``row`` of a segment of rows of
        length n (a ``(rows, N)`` shape, or ``(N,)`` as row 0).
    raw : bool
        ``entry0(buf, ints, meas, ref, raw)`` also takes the measurement as measured (``meas``
        is the predicted one when a delay is declared).
    """
    (s_u, u_rows), u_row = layout_rows(table, u[0]), u[1]
    (s_i, i_rows), tf_row = layout_rows(table, tau_f_hat[0]), tau_f_hat[1]
    fn, cacheable = bound_copy(_entry_template_raw if raw else _entry_template, entry0, f"{prefix}_entry",
                               {"entry0": entry0, "S_U": int(s_u), "U_ROWS": int(u_rows), "U_ROW": int(u_row),
                                "S_I": int(s_i), "I_ROWS": int(i_rows), "TF_ROW": int(tf_row)})
    fn.__doc__ = "Packed-buffer entry point: the delay predictor (control/delay.py) if declared, then the step."
    entry = njit(cache=cacheable, inline="always")(fn)
    fn, cacheable = bound_copy(_compiled_template, entry0, f"{prefix}_compiled", {"entry": entry})
    fn.__doc__ = "Kernel of the compiled loop (flexjoint.compiler.runner.CompiledStep): same as ``step``."
    compiled = njit(cache=cacheable, inline="always")(fn)
    return entry, compiled
