"""Uncertainty sweeps: run controllers over many plants (Monte Carlo, grids, error budgets).

``flexjoint.sweep.run(spec, executor=...)`` mirrors ``flexjoint sweep SWEEP.toml --out DIR``::

    from flexjoint import sweep
    df = sweep.run("examples/sweep_mc.toml", out="sweeps/mc", jobs=2)   # pandas.DataFrame
    df.groupby("controller")["rmse_e_theta_deg_2"].median()

See :mod:`flexjoint.sweep.spec` (validation and expansion; the file's schema :mod:`flexjoint.sweep.schema`,
what varies :mod:`flexjoint.sweep.vary`, error budgets :mod:`flexjoint.sweep.budget`), :mod:`flexjoint.sweep.execute` (executors,
resume), :mod:`flexjoint.sweep.report` (summary, figures, report.html).
"""

from .execute import TIMING_COLUMNS, SweepInterrupted, SweepOutputError, run
from .schema import SweepError
from .spec import MAX_RUNS, RunTask, Sweep, load_sweep, parse_sweep

__all__ = ["run", "load_sweep", "parse_sweep", "Sweep", "RunTask", "SweepError", "SweepInterrupted", "SweepOutputError",
           "TIMING_COLUMNS", "MAX_RUNS"]
