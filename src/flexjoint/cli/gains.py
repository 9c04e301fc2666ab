"""``flexjoint gains``: the cascaded controller's gains, condition (25), the linearised loop's poles."""

from __future__ import annotations

import json
from typing import List, Optional

import typer
from rich.table import Table

from .common import console, err_console, escape, fail


def _parse_poles(specs: List[str], n: int):
    poles = []
    for s in specs:
        try:
            p = [complex(x.strip().replace(" ", "").replace("i", "j")) for x in s.split(",") if x.strip()]
        except ValueError:
            fail(f"--poles: cannot read {s!r}; expected 5 comma-separated numbers in rad/s, "
                 "e.g. '-10,-60,-150,-300+80j,-300-80j'")
        if len(p) != 5:
            fail(f"--poles: expected 5 poles per joint, got {len(p)} in {s!r}")
        poles.append(p)
    if len(poles) == 1:
        poles = poles * n
    if len(poles) != n:
        fail(f"--poles: give one set of 5 poles (used for every joint) or one per joint ({n}), got {len(poles)}")
    return poles


def gains(
    robot: str = typer.Option("miro3", "--robot", help="Shipped robot name or robot .toml path."),
    poles: Optional[List[str]] = typer.Option(None, "--poles", help=(
        "5 comma-separated closed-loop poles [rad/s] for pole placement, e.g. '-10,-60,-150,-300+80j,-300-80j'; "
        "once for all joints or repeated once per joint. Default: the robot file's gains (miro3: Table II) or, "
        "without any, per joint the first pattern w_r*(-0.05b, -b, -cb, -d(1±0.2j)), w_r = sqrt(K(1/J+1/m)), "
        "of a deterministic search over b, d, c giving positive gains and condition (25) with a 1.25 margin "
        "(flexjoint.control.default_cascaded_gains).")),
    relative: bool = typer.Option(False, "--relative/--no-relative", help=(
        "--poles are multiples of each joint's resonance w_r = sqrt(K(1/J+1/m)), m = M_ii(q_home) "
        "(one pattern fits every joint), e.g. '-0.01,-0.1,-0.3,-1.6+0.32j,-1.6-0.32j'.")),
    lam: float = typer.Option(10.0, "--lam", help="Λ [1/s] for --poles."),
    kq: float = typer.Option(5.0, "--kq", help="K_q [Nm s/rad] for --poles."),
    json_out: bool = typer.Option(False, "--json/--no-json", help="Print JSON."),
    robust: bool = typer.Option(False, "--robust/--no-robust", help=(
        "Sampled-data-aware design (control/robust_gains.py): rho < 1 with a margin for the paper's 200/100 Hz "
        "filters and 0..--delay samples of delay; prints rho per delay.")),
    delay: int = typer.Option(3, "--delay", help="Largest delay [samples] for --robust."),
    scenario: str = typer.Option("paper", "--scenario", help=(
        "Scenario of the sampled-loop check shown last (plant, filters, delay, rate): the check a run makes "
        "before it starts with gains the tool chose (there along the run's reference).")),
):
    """Gains of the cascaded controller, condition (25) and the poles of the linearised loop at q_home."""
    import numpy as np

    from .. import load_robot
    from ..control import default_cascaded_gains
    from ..control import gains as G

    try:
        model = load_robot(robot)
    except Exception as e:  # noqa: BLE001 - any load failure is a bad input
        fail(f"--robot: {e}")
    M = model.M(model.q_home)
    if poles:
        if lam <= 0 or kq <= 0:
            fail(f"--lam and --kq must be > 0, got {lam}, {kq}")
        P = _parse_poles(poles, model.n)
        if relative:
            md = np.diag(M)
            wr = np.sqrt(np.asarray(model.K) * (1.0 / np.asarray(model.J) + 1.0 / md))
            P = [[z * wr[i] for z in P[i]] for i in range(model.n)]
        try:
            g = G.place_poles(model.J, model.K, np.diag(M), P, lam=lam, kq=kq)
        except ValueError as e:
            fail(f"--poles: {e}")
        source = (f"pole placement at q_home with the given poles{' x joint resonance' if relative else ''}, "
                  f"lam = {lam:g}, k_q = {kq:g}")
    elif robust:
        if delay < 0:
            fail(f"--delay must be an integer >= 0, got {delay}")
        from ..control.robust_gains import robust_gains

        rg = robust_gains(model, delay_max=delay,
                          progress=None if json_out else (lambda s: console.print(f"[dim]{escape(s)}[/]")))
        g, source = rg.gains, rg.text
    else:
        from ..control.gains.defaults import default_predictor_samples

        g, source = default_cascaded_gains(model)
        pred = default_predictor_samples(model)
        if pred:
            source += (f"; the cascaded controller runs the {pred}-sample motor-side predictor with these gains "
                       "(delay_samples, control/delay.py)")
    rep = G.gains_report(model.J, model.K, M, g, model.joint_names)
    if robust and not poles:
        rep["robust"] = rg.to_dict()
    rep = {"robot": model.name, "gains_source": source, "posture_deg": np.rad2deg(model.q_home).tolist(), **rep}
    from ..experiments.preflight import design_verdicts

    try:
        # the default design: the controllers as a run builds them (with the predictor the design assumes)
        verdicts = design_verdicts(model, scenario, gains=g if (poles or robust) else None)
    except ValueError as e:
        fail(f"--scenario: {e}")
    rep["sampled_loop"] = {"scenario": scenario, **{k: {"stable": v.stable, "rho": v.rho, "checks": v.checks,
                                                         "reason": v.reason, "suggestion": v.suggestion}
                                                     for k, v in verdicts.items()}}
    if json_out:
        print(json.dumps(rep, indent=2))
        _warn_gains(rep)
        return
    tab = Table(title=f"{model.name}: cascaded gains")
    for c in ("joint", "k_I", "k_P", "k_D", "k_T/k", "k_S/k", "k_q", "λ", "(25) rhs", "holds"):
        tab.add_column(c)
    for j in rep["joints"]:
        gg = j["gains"]
        tab.add_row(j["name"], f"{gg['k_I']:.5g}", f"{gg['k_P']:.5g}", f"{gg['k_D']:.5g}", f"{gg['k_T_over_k']:.4g}",
                    f"{gg['k_S_over_k']:.4g}", f"{gg['k_q']:.3g}", f"{gg['lam']:.3g}", f"{j['condition25_rhs']:.3g}",
                    "yes" if j["condition25_holds"] else "[red]no[/]")
    console.print(tab)
    console.print(f"Gains: {escape(source)}")
    for j in rep["joints"]:
        console.print(f"  poles of {j['name']} [rad/s]: "
                      + ", ".join(f"{a:.4g}{b:+.4g}j" if b else f"{a:.4g}" for a, b in j["poles"]))
    console.print(f"Linearised loop stable: {rep['stable']}; slowest pole {rep['slowest_pole'][0]:.3g} rad/s.")
    if "robust" in rep:
        r = rep["robust"]
        console.print(f"Robust design {'feasible' if r['feasible'] else '[red]INFEASIBLE[/]'}; max rho (sampled loop, "
                      "laws " + ", ".join(r["options"]["laws"]) + ") per delay: "
                      + ", ".join(f"d={d}: {v:.6f}" for d, v in r["rho_by_delay"].items())
                      + f"; margin: decay >= {r['options']['min_decay']:g} 1/s, damping >= {r['options']['min_damping']:g}")
    for name, v in verdicts.items():
        console.print(f"Sampled loop of {name} in scenario {escape(scenario)} (rest, 0.3 and 1 rad/s at q_home; a run "
                      f"checks along its reference): "
                      + (f"stable, rho = {v.rho:.6f}" if v.stable else f"[red]UNSTABLE[/], rho = {v.rho:.6f}: a run "
                         f"with these gains is refused; {escape(v.suggestion)}"), highlight=False)
    _warn_gains(rep)


def _warn_gains(rep) -> None:
    """Warnings (stderr) for a violated stability condition (25) or an unstable linearised loop."""
    bad = [j for j in rep["joints"] if not j["condition25_holds"]]
    if bad:
        err_console.print(
            f"[yellow]warning:[/] condition (25) K_q > ¼ K A⁻¹ K_S² (Λ K_P⁻¹ + (K_D + K_S)⁻¹) is violated on "
            f"{len(bad)} of {len(rep['joints'])} joints ("
            + ", ".join(f"{j['name']}: k_q = {j['gains']['k_q']:.3g} ≤ {j['condition25_rhs']:.3g}" for j in bad)
            + "); the paper's stability proof does not cover these gains: raise --kq or choose other poles",
            highlight=False)
    if not rep["stable"]:
        err_console.print("[yellow]warning:[/] the linearised closed loop at q_home is unstable with these gains",
                          highlight=False)
