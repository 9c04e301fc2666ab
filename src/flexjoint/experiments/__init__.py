"""The paper's experiments as data and the runner that simulates them.

- :mod:`.spec` — frozen dataclasses (Experiment, RunSpec, TrajectorySpec, FigureSpec, RunJob) and
  the expansion of experiments into unique runs;
- :mod:`.paper` — the seven experiments of SPEC §10 (fig3, fig5–fig10);
- :mod:`.paper_numbers` — the numbers the paper states, with their source sentences;
- :mod:`.runner` — parallel execution, storage under ``runs/<run_id>/``;
- :mod:`.metrics` — numbers from saved runs;
- :mod:`.prefill` — numba's cache filled with the kernels of every run.

The one-command reproduction (runs and report) is :func:`flexjoint.report.reproduce.reproduce`.
"""

from .paper import EXPERIMENTS, experiment_ids, get_experiments
from .spec import Experiment, FigureSpec, Panel, RunJob, RunKey, RunSpec, TrajectorySpec, expand_runs

__all__ = ["EXPERIMENTS", "experiment_ids", "get_experiments", "Experiment", "FigureSpec", "Panel", "RunJob",
           "RunKey", "RunSpec", "TrajectorySpec", "expand_runs"]

