"""The paper's experiments as data, the runner that simulates them, and the one-command reproduction.

- :mod:`.spec` — frozen dataclasses (Experiment, RunSpec, TrajectorySpec, FigureSpec, RunJob) and
  the expansion of experiments into unique runs;
- :mod:`.paper` — the seven experiments of SPEC §10 (fig3, fig5–fig10);
- :mod:`.paper_numbers` — the numbers the paper states, with their source sentences;
- :mod:`.runner` — parallel execution, storage under ``runs/<run_id>/``;
- :mod:`.metrics` — numbers from saved runs;
- :mod:`.reproduce` — ``reproduce(out_dir, ...)``.
"""

from .paper import EXPERIMENTS, experiment_ids, get_experiments
from .spec import Experiment, FigureSpec, Panel, RunJob, RunKey, RunSpec, TrajectorySpec, expand_runs

__all__ = ["EXPERIMENTS", "experiment_ids", "get_experiments", "Experiment", "FigureSpec", "Panel", "RunJob",
           "RunKey", "RunSpec", "TrajectorySpec", "expand_runs", "reproduce"]


def reproduce(*args, **kwargs):
    """See :func:`flexjoint.experiments.reproduce.reproduce`.

    Parameters
    ----------
    *args, **kwargs
        Passed on to :func:`flexjoint.experiments.reproduce.reproduce` (imported on first call).
    """
    from .reproduce import reproduce as _r

    return _r(*args, **kwargs)
