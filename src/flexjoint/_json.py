"""Plain JSON values of metadata (light: numpy only, no simulator), for ``meta.json`` and the
identities of saved runs."""

from __future__ import annotations

import numpy as np

__all__ = ["jsonable"]


def jsonable(o):
    """``o`` with tuples as lists, numpy values as Python numbers, NaN as None and ±inf as "inf".

    Parameters
    ----------
    o : object
        Nested dicts, lists, tuples, numpy arrays and scalars.

    Returns
    -------
    object
        JSON-able.
    """
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, (np.floating,)):
        o = float(o)
    if isinstance(o, float) and not np.isfinite(o):
        return None if np.isnan(o) else ("inf" if o > 0 else "-inf")
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    return o
