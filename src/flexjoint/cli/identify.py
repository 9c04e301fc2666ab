"""``flexjoint excite friction|rigid`` and ``flexjoint identify friction|rigid`` (thin).

Exit codes as the main CLI: 0 success, 2 bad input (one message naming file, column or row).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import List, Optional

import typer

from .common import console, err_console, escape, fail

excite_app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                         help="Design identification experiments: write run configs that `flexjoint simulate` runs.")
identify_app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                           help="Identify friction or rigid-body parameters from measured logs.")


def _console():
    return console, err_console


def _fail(msg):
    fail(escape(str(msg)))


def _load_model(robot):
    from .. import load_robot

    try:
        return load_robot(robot)
    except Exception as e:  # noqa: BLE001 - any load failure is a bad input
        _fail(f"--robot: {e}")


def _robot_ref(robot: str, out: Path) -> str:
    p = Path(robot)
    if p.suffix == ".toml" or p.exists():
        import os

        return os.path.relpath(p.resolve(), out.resolve())
    return robot


def _check_scenario(scenario):
    from ..sim import get_scenario

    try:
        get_scenario(scenario)
    except ValueError as e:
        _fail(f"--scenario: {e}")


@excite_app.command("friction")
def excite_friction(
    robot: str = typer.Option("miro3", "--robot", help="Shipped robot name or robot .toml path."),
    scenario: str = typer.Option("paper", "--scenario", help="Scenario of the run config (paper | ideal)."),
    controller: str = typer.Option("cascaded", "--controller", help="Controller tracking the excitation."),
    out: Path = typer.Option(..., "--out", help="Output directory."),
):
    """Constant-velocity strokes (log-spaced speeds, both directions, wide range) + presliding motions."""
    from ..identify.excite import design_to_toml, friction_excitation
    from ..identify.report import write_json

    console, _ = _console()
    _check_scenario(scenario)
    model = _load_model(robot)
    d = friction_excitation(model)
    out.mkdir(parents=True, exist_ok=True)
    (out / "friction.toml").write_text(design_to_toml(d, _robot_ref(robot, out), scenario, controller,
                                                      title=f"friction excitation of {model.name} (flexjoint excite friction)"))
    write_json(out / "friction_design.json", {"duration_s": d.duration, "identifiability": d.identifiability})
    console.print(f"Wrote {out / 'friction.toml'} ({d.duration:.1f} s) and friction_design.json; run it with "
                  f"`flexjoint simulate {out / 'friction.toml'} --log-format identify --out RUN`.")


@excite_app.command("rigid")
def excite_rigid(
    robot: str = typer.Option("miro3", "--robot", help="Shipped robot name or robot .toml path."),
    scenario: str = typer.Option("paper", "--scenario", help="Scenario of the run config (paper | ideal)."),
    controller: str = typer.Option("cascaded", "--controller", help="Controller tracking the excitation."),
    harmonics: int = typer.Option(5, "--harmonics", min=1, help="Harmonics per joint."),
    period: float = typer.Option(8.0, "--period", min=0.5, help="Fundamental period [s]."),
    periods: int = typer.Option(3, "--periods", min=1, help="Periods in the run."),
    iters: Optional[int] = typer.Option(None, "--iters", min=0, help="Optimiser iterations (default 40 for <= 3 joints, else 15)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the starting coefficients."),
    out: Path = typer.Option(..., "--out", help="Output directory."),
):
    """Band-limited Fourier trajectory optimised for the condition number of the base regressor."""
    from ..identify.excite import design_to_toml, rigid_excitation
    from ..identify.report import write_json

    console, _ = _console()
    _check_scenario(scenario)
    model = _load_model(robot)
    t0 = time.perf_counter()
    with console.status("optimising the excitation (condition number of the base regressor)..."):
        d = rigid_excitation(model, harmonics=harmonics, period=period, periods=periods, iters=iters, seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    (out / "rigid.toml").write_text(design_to_toml(d, _robot_ref(robot, out), scenario, controller,
                                                   title=f"rigid-body excitation of {model.name} (flexjoint excite rigid)"))
    write_json(out / "rigid_design.json", {"duration_s": d.duration, "identifiability": d.identifiability})
    idf = d.identifiability
    console.print(f"Wrote {out / 'rigid.toml'} ({d.duration:.1f} s): {idf['base_parameters']} base parameters, "
                  f"scaled condition number {idf['condition_number_scaled']:.3g} "
                  f"(start {idf['condition_number_start']:.3g}), {time.perf_counter() - t0:.1f} s.")


def _load_logs(paths, n, require_motor):
    from ..identify.logs import LogError, load_log

    out = []
    for p in paths:
        try:
            out.append(load_log(p, n, require_motor=require_motor))
        except LogError as e:
            _fail(e)
    return out


@identify_app.command("friction")
def identify_friction_cmd(
    logs: List[Path] = typer.Argument(..., help="One or more logs (CSV or Parquet, see README)."),
    robot: str = typer.Option("miro3", "--robot", help="Shipped robot name or robot .toml path."),
    out: Path = typer.Option(..., "--out", help="Output directory."),
    fix_J: bool = typer.Option(False, "--fix-J", help="Use the robot file's J instead of identifying it."),
    no_stribeck: bool = typer.Option(False, "--no-stribeck", help="Keep f_s = f_c (no Stribeck bump)."),
    cutoff: float = typer.Option(40.0, "--cutoff-hz", min=1.0, help="Zero-phase low-pass of the signals [Hz]."),
    u_delay_ms: Optional[float] = typer.Option(None, "--u-delay-ms", help=(
        "Delay of the logged command u against theta, tau [ms]; default: estimated from the data (0 = off).")),
):
    """LuGre friction with the load term per joint: static (robust LS) + dynamic (simulate and fit)."""
    from ..identify.friction import FrictionOptions, identify_friction
    from ..identify.logs import LogError
    from ..identify.report import friction_figures, write_identified_robot, write_json, write_report

    console, _ = _console()
    model = _load_model(robot)
    lg = _load_logs(logs, model.n, True)
    t0 = time.perf_counter()
    opt = FrictionOptions(cutoff_hz=cutoff, fit_J=not fix_J, stribeck=not no_stribeck,
                          u_delay=None if u_delay_ms is None else 1e-3 * u_delay_ms)
    with console.status("identifying friction...") as st:
        try:
            res = identify_friction(lg, model.J, opt,
                                    progress=lambda k, n: st.update(f"identifying friction: joint {k}/{n} done"))
        except LogError as e:
            _fail(e)
    out.mkdir(parents=True, exist_ok=True)
    vals = res.table("values")
    notes = [f"joint {i + 1}: {x}" for i, j in enumerate(res.joints) for x in j.notes]
    data = {
        "robot": model.name, "logs": [str(p) for p in logs], "kind": "friction",
        "friction": {k: vals[k] for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s")},
        "friction_se": {k: v for k, v in res.table("se").items()},
        "J": vals["J"], "J_se": res.table("se")["J"], "J_robot_file": list(map(float, model.J)),
        "u_delay_s": res.u_delay_s,
        "u_delay_estimated": opt.u_delay is None,
        "fit": {"rms_residual_Nm": [j.rms_residual for j in res.joints], "rms_y_Nm": [j.rms_y for j in res.joints],
                "samples": [j.n_samples for j in res.joints]},
        "uncertainty": ("standard errors: cluster-robust (block sandwich, blocks of %g s) covariance of the fit; they "
                        "measure the noise, not biases of the data (e.g. a log at a lower rate than the control loop "
                        "sees only some of the commands u)" % opt.block_s),
        "notes": notes,
        "kept_from_robot_file": {k: [i + 1 for i, v in enumerate(vals[k]) if v is None]
                                 for k in ("J", "f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s")},
        "curves": [j.curve for j in res.joints],
        "wall_time_s": time.perf_counter() - t0,
    }
    write_identified_robot(model, out, pi=None, friction=vals, J=vals["J"] if opt.fit_J else None)
    write_json(out / "identification.json", data)
    figs = friction_figures(out, res)
    write_report(out, f"flexjoint identify friction — {model.name}", data, figs)
    _print_friction(console, data)
    console.print(f"Wrote {out}/(identified.toml, identification.json, report.html) in {data['wall_time_s']:.1f} s.")


def _print_friction(console, data):
    from rich.table import Table

    fr = data["friction"]
    n = len(fr["f_c"])
    tab = Table(title="identified friction (± standard error)")
    tab.add_column("param")
    for i in range(n):
        tab.add_column(f"joint {i + 1}", justify="right")
    se = data["friction_se"]
    for k in ("J", "f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s"):
        v = data["J"] if k == "J" else fr[k]
        s = se.get(k, [None] * n)
        tab.add_row(k, *[("n/a" if v[i] is None else f"{v[i]:.5g}" + ("" if s[i] is None else f" ± {s[i]:.2g}"))
                         for i in range(n)])
    console.print(tab)
    for x in data["notes"]:
        console.print(f"  note: {x}", highlight=False, markup=False)


@identify_app.command("rigid")
def identify_rigid_cmd(
    log: Path = typer.Argument(..., help="Log (CSV or Parquet, see README)."),
    robot: str = typer.Option("miro3", "--robot", help="Shipped robot name or robot .toml path."),
    out: Path = typer.Option(..., "--out", help="Output directory."),
    holdout: float = typer.Option(0.0, "--holdout", help="Last fraction of the log kept for validation, 0 <= F < 1."),
    payload_only: bool = typer.Option(False, "--payload-only", help="Identify only a point-mass payload at the tool."),
    joint_terms: str = typer.Option("auto", "--joint-terms", help=(
        "Per-joint Coulomb+viscous+offset terms: auto (only for logs without motor columns), none, friction.")),
    cutoff: float = typer.Option(8.0, "--cutoff-hz", min=0.5, help="Zero-phase low-pass of q and tau [Hz]."),
):
    """Base parameters (weighted LS), physically consistent full parameters (log-Cholesky) or a payload."""
    from ..identify.logs import LogError
    from ..identify.report import rigid_figures, write_identified_robot, write_json, write_report
    from ..identify.rigid import RigidOptions, identify_rigid

    console, _ = _console()
    if not 0.0 <= holdout < 1.0:
        _fail(f"--holdout: must be a fraction in [0, 1), got {holdout}")
    if joint_terms not in ("auto", "none", "friction"):
        _fail(f"--joint-terms: expected auto, none or friction, got {joint_terms!r}")
    model = _load_model(robot)
    lg = _load_logs([log], model.n, False)[0]
    t0 = time.perf_counter()
    opt = RigidOptions(mode="payload" if payload_only else "full", holdout=holdout, cutoff_hz=cutoff,
                       joint_terms=joint_terms)
    with console.status("identifying rigid-body parameters..."):
        try:
            res = identify_rigid(lg, model, opt)
        except LogError as e:
            _fail(e)
    out.mkdir(parents=True, exist_ok=True)
    data = {"robot": model.name, "logs": [str(log)], "kind": "rigid", **res.to_dict(),
            "log_timing": lg.dt_stats(), "wall_time_s": time.perf_counter() - t0}
    write_identified_robot(model, out, pi=res.pi)
    write_json(out / "identification.json", data)
    figs = rigid_figures(out, res)
    write_report(out, f"flexjoint identify rigid — {model.name}", data, figs)
    v = data["validation"]
    console.print(f"torque NRMSE per joint ({v['on']}): identified "
                  + ", ".join(f"{100 * x:.3g} %" for x in v["nrmse_per_joint"]) + "; nominal "
                  + ", ".join(f"{100 * x:.3g} %" for x in v["nominal_nrmse_per_joint"]))
    if res.payload_kg is not None:
        pl = "not identifiable" if res.payload_kg != res.payload_kg else f"{res.payload_kg:.4g} kg"
        console.print(f"payload: {pl} (standard error {res.payload_se:.2g} kg) at the tool point")
    for x in res.notes:
        console.print(f"  note: {x}", highlight=False, markup=False)
    console.print(f"Wrote {out}/(identified.toml, identification.json, report.html) in {data['wall_time_s']:.1f} s.")
