r"""Gain design and linear analysis for the cascaded controller (Controller 2) and the PID baseline.

Pure numpy/scipy: every function takes plain arrays (``J``, ``K`` of shape ``(n,)``, ``M`` of
shape ``(n, n)``), never a robot model object. Equations are those of ``shared/SPEC.md`` §2, §5,
§6 (paper: Le-Tien & Albu-Schäffer). One idea a module; every public name is re-exported here,
so ``from flexjoint.control.gains import X`` is the import to use:

- :mod:`.containers` — :class:`CascadedGains`, :class:`JointGains`, Table II, input checks;
- :mod:`.design` — single-joint characteristic polynomial P(s) and pole placement (SPEC §6);
- :mod:`.condition` — stability condition (25) and the Lyapunov function W, H, Ẇ (SPEC §2);
- :mod:`.linear` — the linearised multi-joint loop, its poles, and :func:`gains_report`;
- :mod:`.pid_rule` — the PID baseline's gain rule (SPEC §5).
"""

from __future__ import annotations

from .condition import Condition25Result, condition25, lyapunov_dissipation, lyapunov_H, lyapunov_W
from .containers import (
    GAIN_FIELDS,
    STATE_BLOCKS,
    CascadedGains,
    GainDesignError,
    JointGains,
    JointPoleDesign,
    table2_gains,
)
from .design import characteristic_polynomial, joint_poles, place_joint_poles, place_poles
from .linear import closed_loop_matrix, closed_loop_poles, gains_report
from .pid_rule import PIDGains, pid_elastic_matrix, pid_gains

__all__ = [
    "GainDesignError",
    "CascadedGains",
    "JointGains",
    "JointPoleDesign",
    "Condition25Result",
    "PIDGains",
    "STATE_BLOCKS",
    "GAIN_FIELDS",
    "table2_gains",
    "characteristic_polynomial",
    "place_joint_poles",
    "place_poles",
    "joint_poles",
    "condition25",
    "closed_loop_matrix",
    "closed_loop_poles",
    "lyapunov_H",
    "lyapunov_W",
    "lyapunov_dissipation",
    "pid_gains",
    "pid_elastic_matrix",
    "gains_report",
]
