"""Find saved runs in any directory and describe them as one experiment, for ``flexjoint report``.

``flexjoint report DIR`` works on a directory written by ``reproduce`` (it has ``plan.json``:
the paper's experiments), by ``simulate`` or by anything else that saved runs: ``DIR/runs/*/``
or ``DIR/*/`` run directories (``meta.json`` + ``signals.parquet``). Without a usable plan, the
complete runs become one experiment ``runs`` (one line per run; e_θ and e_q with RMSE bars, τ
and u) over each run's whole duration.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..sim.store import is_run_dir, run_dir_state
from .spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec

__all__ = ["find_runs", "experiment_from_runs", "NoRunsError"]


class NoRunsError(ValueError):
    """The directory holds no saved run (the message names it and says what is expected)."""


def find_runs(directory) -> tuple[Path, list[str], list[tuple[str, str]]]:
    """``(runs_dir, complete run ids, [(incomplete run id, reason)])`` under ``directory``.

    Looks in ``directory/runs`` when it exists, else in ``directory`` itself; hidden
    directories (a writer's temporaries) are ignored.

    Parameters
    ----------
    directory : str or pathlib.Path
        A ``reproduce`` or ``simulate`` output directory, or a directory of run directories.

    Raises
    ------
    NoRunsError
        ``directory`` does not exist or holds no run directory at all.
    """
    d = Path(directory)
    if not d.is_dir():
        raise NoRunsError(f"{d}: not a directory; expected a directory of saved runs (written by `flexjoint "
                          "reproduce` or `flexjoint simulate`)")
    runs_dir = d / "runs" if (d / "runs").is_dir() else d
    complete, incomplete = [], []
    for r in sorted(p for p in runs_dir.iterdir() if is_run_dir(p)):
        if not ((r / "meta.json").exists() or (r / "signals.parquet").exists()):
            continue
        state, why = run_dir_state(r)
        (complete.append(r.name) if state == "complete" else incomplete.append((r.name, why)))
    if not complete and not incomplete:
        raise NoRunsError(f"{d}: no saved runs found (expected run directories with meta.json and signals.parquet "
                          f"in {d / 'runs'} or {d})")
    return runs_dir, complete, incomplete


def experiment_from_runs(runs_dir, run_ids) -> tuple[Experiment, dict, str, str]:
    """One experiment showing ``run_ids``: ``(experiment, mapping, scenario, robot)``.

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    run_ids : sequence of str
        The runs to show.
    """
    from .paper import CONTROLLER_LABELS

    metas = {}
    for rid in run_ids:
        try:
            metas[rid] = json.loads((Path(runs_dir) / rid / "meta.json").read_text())
        except (OSError, ValueError):
            metas[rid] = {}
    ctrls = [m.get("controller_name") or (m["controller"].get("name", "?") if isinstance(m.get("controller"), dict)
                                          else "?") for m in metas.values()]
    unique = len(set(ctrls)) == len(ctrls)
    specs = []
    for (rid, m), c in zip(metas.items(), ctrls):
        label = CONTROLLER_LABELS.get(c, c) if unique and len(run_ids) <= 3 else rid
        specs.append(RunSpec.of(rid, label, c))
    durations = [float(m.get("duration") or 0.0) for m in metas.values()] or [1.0]
    duration = max(durations) or 1.0
    n = max(int(m.get("n") or 0) for m in metas.values()) if metas else 0
    joints = tuple(range(n or 1))
    scen = sorted({str(m.get("scenario_name", "?")) for m in metas.values()})
    robots = sorted({str(m.get("robot", "miro3")) for m in metas.values()})
    traj = sorted({str((m.get("trajectory_spec") or {}).get("name", "?")) for m in metas.values()})
    exp = Experiment(
        id="runs", title=f"{len(run_ids)} saved run(s): robot {', '.join(robots)}, trajectory {', '.join(traj)}",
        trajectory=TrajectorySpec(traj[0] if len(traj) == 1 else "various"), duration=duration, runs=tuple(specs),
        window=(0.0, duration),
        figures=(FigureSpec("e_theta", (Panel("e_theta", joints),), rmse_bars="e_theta"),
                 FigureSpec("e_q", (Panel("e_q", joints),), rmse_bars="e_q"),
                 FigureSpec("tau", (Panel("tau", joints), Panel("u", joints)))),
        robot=robots[0],
        description="Every complete run found in the directory, over its whole duration.",
    )
    mapping = {"runs": {rs.key: rs.key for rs in specs}}
    return exp, mapping, ", ".join(scen), robots[0]
