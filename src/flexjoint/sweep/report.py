"""Sweep results: ``summary.json``, figures and a self-contained ``report.html`` from the table.

Everything here is computed from ``runs.parquet`` (the table returned by
:func:`flexjoint.sweep.run`), never from a new simulation.

Figures (PNG, degrees), ``figures/``:

- ``rmse_e_theta.png`` / ``rmse_e_q.png``: per joint, per controller, a box plot with every run
  as a point (runs whose status is not ``ok`` in red);
- ``cdf_worst_rmse.png``: the CDF of the worst joint's e_θ RMSE per controller;
- grid sweeps: ``grid_<controller>.png``, a heat map of the worst joint's e_θ RMSE over the first
  two varied fields with the stability boundary (cells whose run is not ``ok`` are crossed and
  outlined) — one varied field: RMSE against it;
- budget: ``budget.png``, each difference's share of the error as bars.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import platform
from pathlib import Path

import numpy as np

__all__ = ["summarise", "budget_table", "write_report", "draw_figures"]


def _n_joints(df) -> int:
    return sum(1 for c in df.columns if c.startswith("rmse_e_theta_deg_"))


def _worst(df, sig="e_theta"):
    n = _n_joints(df)
    return df[[f"rmse_{sig}_deg_{j + 1}" for j in range(n)]].max(axis=1, skipna=False)


def _stats(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return None
    return {"median": float(np.median(x)), "p90": float(np.percentile(x, 90)), "max": float(np.max(x)),
            "mean": float(np.mean(x)), "min": float(np.min(x))}


def summarise(spec, df) -> dict:
    """Per controller: counts by status, statistics of the RMSEs (ok runs) and of the worst joint.

    Parameters
    ----------
    spec : Sweep
        The sweep.
    df : pandas.DataFrame
        Its table (one row per run).
    """
    n = _n_joints(df) if len(df) else spec.n
    out = {}
    for label, *_ in spec.controllers:
        d = df[df["controller"] == label] if len(df) else df
        if not len(d):
            out[label] = {"runs": 0}
            continue
        ok = d[d["status"] == "ok"]
        e = {"runs": int(len(d)), "status_counts": {str(k): int(v) for k, v in d["status"].value_counts().items()},
             "ok_fraction": float(len(ok) / len(d))}
        for sig in ("e_theta", "e_q"):
            e[f"rmse_{sig}_deg"] = [_stats(ok[f"rmse_{sig}_deg_{j + 1}"]) for j in range(n)]
            e[f"worst_joint_rmse_{sig}_deg"] = _stats(_worst(ok, sig))
        e["max_abs_u_Nm"] = [float(d[f"max_abs_u_Nm_{j + 1}"].max()) for j in range(n)]
        e["runs_at_limit"] = int((d["time_at_limit_s"] > 0).sum())
        e["median_wall_time_s"] = float(d["wall_time_s"].median())
        out[label] = e
    return out


def budget_table(spec, df) -> dict:
    """Each difference's share of the error, per controller and joint.

    With E(x) the e_θ RMSE of a case, ``total = E(base) − E(reference)``; ``removed`` =
    E(base) − E(base with this difference switched to the reference) ("one at a time");
    ``only`` = E(reference with only this difference of the base) − E(reference) ("all but
    one"). Shares are these over ``total``. Rows are ordered by ``removed`` on the *dominant
    joint* (the joint with the largest base error).

    Parameters
    ----------
    spec : Sweep
        A ``kind = "budget"`` sweep.
    df : pandas.DataFrame
        Its table.
    """
    n = _n_joints(df)
    res = {}
    cols = [f"rmse_e_theta_deg_{j + 1}" for j in range(n)]
    for label, *_ in spec.controllers:
        d = df[df["controller"] == label]
        if not len(d):
            continue

        def E(case):
            r = d[d["case"] == case]
            return r[cols].to_numpy(float)[0] if len(r) else np.full(n, np.nan)

        eb, er = E("base"), E("reference")
        total = eb - er
        dom = int(np.nanargmax(eb)) if np.any(np.isfinite(eb)) else 0
        rows = []
        for g in [x for x in dict.fromkeys(d["budget_group"]) if x]:
            ew, eo = E(f"without {g}"), E(f"only {g}")
            st = {s: str(d[d["case"] == f"{w} {g}"]["status"].iloc[0]) for s, w in (("without", "without"), ("only", "only"))
                  if len(d[d["case"] == f"{w} {g}"])}
            rows.append({"difference": g, "rmse_without_deg": ew.tolist(), "rmse_only_deg": eo.tolist(),
                         "removed_deg": (eb - ew).tolist(), "only_deg": (eo - er).tolist(),
                         "share_removed": ((eb - ew) / total).tolist(), "share_only": ((eo - er) / total).tolist(),
                         "status": st})
        rows.sort(key=lambda r: -(r["removed_deg"][dom] if np.isfinite(r["removed_deg"][dom]) else -np.inf))
        res[label] = {"rmse_base_deg": eb.tolist(), "rmse_reference_deg": er.tolist(), "dominant_joint": dom + 1,
                      "status_base": str(d[d["case"] == "base"]["status"].iloc[0]) if len(d[d["case"] == "base"]) else None,
                      "rows": rows}
    return res


def _fig_to(fig, path: Path):
    import os

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")  # then renamed: never half a file
    try:
        fig.savefig(tmp, format=path.suffix[1:], dpi=110)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def draw_figures(spec, df, fig_dir) -> list[Path]:
    """Draw the sweep's figures into ``fig_dir``; returns their paths.

    Parameters
    ----------
    spec : Sweep
        The sweep.
    df : pandas.DataFrame
        Its table.
    fig_dir : pathlib.Path
        Output directory of the figures.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    if not len(df):
        return paths
    n = _n_joints(df)
    labels = [c[0] for c in spec.controllers]
    rng = np.random.default_rng(0)  # jitter of the points only
    if spec.kind != "budget":
        for sig, sym in (("e_theta", "e_θ"), ("e_q", "e_q")):
            fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.6), squeeze=False)
            for j in range(n):
                ax = axes[0, j]
                col = f"rmse_{sig}_deg_{j + 1}"
                data = []
                for k, lab in enumerate(labels):
                    d = df[df["controller"] == lab]
                    okm = (d["status"] == "ok").to_numpy()
                    v = d[col].to_numpy(float)
                    data.append(v[okm & np.isfinite(v)])
                    x = k + 1 + 0.12 * rng.standard_normal(v.size)
                    lim = (d["time_at_limit_s"] > 0).to_numpy()
                    ax.plot(x[okm & ~lim], v[okm & ~lim], ".", ms=3, alpha=0.5, color="C0")
                    ax.plot(x[okm & lim], v[okm & lim], "^", ms=3, alpha=0.6, color="C1")
                    ax.plot(x[~okm], v[~okm], "x", ms=4, color="C3")
                ax.boxplot([x if x.size else [np.nan] for x in data], showfliers=False)
                ax.set_xticks(range(1, len(labels) + 1), labels, rotation=20, fontsize=8)
                ax.set_yscale("log")
                ax.set_title(f"joint {j + 1}")
                if j == 0:
                    ax.set_ylabel(f"RMSE of {sym} [deg]")
            fig.suptitle(f"{spec.kind}: RMSE of {sym} over {spec.window[0]:g}–{spec.window[1]:g} s "
                         f"({len(df)} runs; orange ▲: |u| reached the limit; red x: status not ok)", fontsize=10)
            fig.tight_layout()
            paths.append(_fig_to(fig, fig_dir / f"rmse_{sig}.png"))
        fig, ax = plt.subplots(figsize=(6, 4))
        for lab in labels:
            w = np.sort(_worst(df[df["controller"] == lab]).to_numpy(float))
            w = np.where(np.isfinite(w), w, np.inf)
            ax.step(w, np.arange(1, w.size + 1) / max(w.size, 1), where="post", label=lab)
        ax.set_xscale("log")
        ax.set_xlabel("worst joint's RMSE of e_θ [deg]")
        ax.set_ylabel("fraction of plants")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("CDF over the sampled plants (diverged runs never reach 1)", fontsize=9)
        fig.tight_layout()
        paths.append(_fig_to(fig, fig_dir / "cdf_worst_rmse.png"))
    if spec.kind == "grid":
        p = spec.paths
        for lab in labels:
            d = df[df["controller"] == lab]
            w = _worst(d).to_numpy(float)
            bad = (d["status"] != "ok").to_numpy()
            safe = "".join(ch if ch.isalnum() else "_" for ch in lab)
            if len(p) >= 2:
                xs = list(dict.fromkeys(d[p[0]]))
                ys = list(dict.fromkeys(d[p[1]]))
                Z = np.full((len(ys), len(xs)), np.nan)
                B = np.zeros((len(ys), len(xs)), bool)
                for xv, yv, wv, bv in zip(d[p[0]], d[p[1]], w, bad):
                    i, k = ys.index(yv), xs.index(xv)
                    if np.isnan(Z[i, k]) or (np.isfinite(wv) and wv > Z[i, k]):
                        Z[i, k] = wv
                    B[i, k] |= bv
                fig, ax = plt.subplots(figsize=(6.4, 5))
                from matplotlib.colors import LogNorm

                Zp = np.where(np.isfinite(Z) & (Z > 0), Z, np.nan)
                fin = Zp[np.isfinite(Zp)]
                norm = LogNorm(vmin=fin.min(), vmax=fin.max()) if fin.size and fin.min() < fin.max() else None
                im = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, Zp, norm=norm,
                                   cmap="viridis", shading="flat")
                fig.colorbar(im, ax=ax, label="worst joint's RMSE of e_θ [deg]")
                yy, xx = np.nonzero(B)
                ax.plot(xx, yy, "x", color="red", ms=8, label="not ok (diverged / saturated / oscillating)")
                if B.any() and (~B).any() and min(B.shape) >= 2:
                    ax.contour(np.arange(len(xs)), np.arange(len(ys)), B.astype(float), levels=[0.5],
                               colors="red", linewidths=1.5)
                ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs],
                              rotation=45, fontsize=7)
                ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys], fontsize=7)
                ax.set_xlabel(p[0])
                ax.set_ylabel(p[1])
                if B.any():
                    ax.legend(fontsize=7, loc="upper right")
                ax.set_title(f"{lab}: " + ("cells not ok crossed, boundary in red" if B.any() else "every run ok (no stability boundary in this range)"), fontsize=9)
                fig.tight_layout()
            else:
                fig, ax = plt.subplots(figsize=(6, 4))
                x = d[p[0]].to_numpy()
                ax.semilogy(x, w, "o-", label="worst joint")
                ax.plot(x[bad], w[bad], "x", color="red", ms=9, label="not ok")
                ax.set_xlabel(p[0])
                ax.set_ylabel("RMSE of e_θ [deg]")
                ax.legend(fontsize=8)
                ax.set_title(lab, fontsize=9)
                fig.tight_layout()
            paths.append(_fig_to(fig, fig_dir / f"grid_{safe}.png"))
    if spec.kind == "budget":
        bt = budget_table(spec, df)
        k = len(bt)
        fig, axes = plt.subplots(1, max(k, 1), figsize=(6 * max(k, 1), 0.5 * max(len(v["rows"]) for v in bt.values()) + 2.2),
                                 squeeze=False)
        for a, (lab, b) in enumerate(bt.items()):
            ax = axes[0, a]
            dj = b["dominant_joint"] - 1
            names = [r["difference"] for r in b["rows"]]
            y = np.arange(len(names))
            ax.barh(y - 0.2, [100 * r["share_removed"][dj] for r in b["rows"]], 0.4, label="one at a time (base without it)")
            ax.barh(y + 0.2, [100 * r["share_only"][dj] for r in b["rows"]], 0.4, label="all but one (reference + only it)")
            ax.set_yticks(y, names, fontsize=8)
            ax.invert_yaxis()
            ax.axvline(0, color="k", lw=0.5)
            ax.set_xlabel(f"share of the e_θ RMSE difference, joint {dj + 1} [%]")
            ax.set_title(f"{lab}: base {b['rmse_base_deg'][dj]:.3g}°, reference {b['rmse_reference_deg'][dj]:.3g}°",
                         fontsize=9)
            ax.legend(fontsize=7)
            ax.grid(axis="x", alpha=0.3)
        fig.tight_layout()
        paths.append(_fig_to(fig, fig_dir / "budget.png"))
    return paths


def _e(x) -> str:
    return html.escape(str(x))


def _g(v, fmt="{:.3g}") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return fmt.format(v)


_CSS = """body{font-family:system-ui,sans-serif;max-width:1150px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #bbb;padding:2px 8px;font-size:90%}
caption{text-align:left;font-weight:600;padding:3px 0}img{max-width:100%;border:1px solid #eee}
pre{white-space:pre-wrap;font-size:80%;background:#f6f6f6;padding:6px}.bad{color:#b00;font-weight:600}"""


def _html(spec, df, summary, figs, budget) -> str:
    n = _n_joints(df) if len(df) else spec.n
    p = [f"<!doctype html><html><head><meta charset='utf-8'><title>flexjoint sweep</title><style>{_CSS}</style></head><body>",
         f"<h1>flexjoint sweep — {_e(spec.file.title or spec.kind)}</h1>",
         f"<p>{len(df)} runs ({len(spec.cases)} cases × {len(spec.controllers)} controllers) of {spec.duration:g} s "
         f"on {_e(spec.robot)}, trajectory {_e(spec.trajectory.name)}, base scenario <b>{_e(spec.base_scenario.name)}</b>; "
         f"metrics over {spec.window[0]:g}–{spec.window[1]:g} s. Wall time {_g(summary.get('wall_time_s'), '{:.1f}')} s, "
         f"{_e(summary.get('executor', ''))}; {summary.get('reused_rows', 0)} rows reused from a previous run.</p>"]
    p.append("<table><caption>Per controller (RMSE statistics over the runs with status ok) [deg]</caption><tr><th>controller</th>"
             "<th>runs</th><th>status</th>" + "".join(f"<th>e_θ{j + 1} median / p90 / max</th>" for j in range(n))
             + "<th>worst joint e_θ median / p90 / max</th><th>runs at |u| limit</th></tr>")
    for lab, e in summary["controllers"].items():
        if not e.get("runs"):
            continue
        cells = ""
        for s in e["rmse_e_theta_deg"] + [e["worst_joint_rmse_e_theta_deg"]]:
            cells += "<td>—</td>" if s is None else f"<td>{_g(s['median'])} / {_g(s['p90'])} / {_g(s['max'])}</td>"
        st = ", ".join(f"{k}: {v}" for k, v in e["status_counts"].items())
        cls = "" if set(e["status_counts"]) == {"ok"} else " class='bad'"
        p.append(f"<tr><td>{_e(lab)}</td><td>{e['runs']}</td><td{cls}>{_e(st)}</td>{cells}<td>{e['runs_at_limit']}</td></tr>")
    p.append("</table>")
    if budget:
        p.append("<h2>Error budget: where does the error come from?</h2><p>From the base scenario, each difference to "
                 f"the reference scenario <b>{_e(spec.reference_scenario.name if spec.reference_scenario else '')}</b> is "
                 "switched off alone (<i>one at a time</i>: base without it) and switched on alone (<i>all but one</i>: "
                 "the reference with only it). Share = change of the e_θ RMSE over (base − reference). Ordered by the "
                 "one-at-a-time change on the joint with the largest base error.</p>")
        for lab, b in budget.items():
            head = "".join(f"<th>joint {j + 1}</th>" for j in range(n))
            rows = [f"<tr><td>base ({_e(b['status_base'])})</td>" + "".join(f"<td>{_g(v, '{:.4g}')}</td>" for v in b["rmse_base_deg"]) + "<td></td></tr>",
                    "<tr><td>reference</td>" + "".join(f"<td>{_g(v, '{:.4g}')}</td>" for v in b["rmse_reference_deg"]) + "<td></td></tr>"]
            for r in b["rows"]:
                cells = "".join(f"<td>{_g(w, '{:.4g}')} ({_g(100 * s if s is not None and math.isfinite(s) else None, '{:+.0f}')} %)</td>"
                                for w, s in zip(r["rmse_without_deg"], r["share_removed"]))
                cells2 = "".join(f"<td>{_g(w, '{:.4g}')} ({_g(100 * s if s is not None and math.isfinite(s) else None, '{:+.0f}')} %)</td>"
                                 for w, s in zip(r["rmse_only_deg"], r["share_only"]))
                rows.append(f"<tr><td>without {_e(r['difference'])}</td>{cells}<td>{_e(r['status'].get('without', ''))}</td></tr>")
                rows.append(f"<tr><td>&nbsp;&nbsp;only {_e(r['difference'])}</td>{cells2}<td>{_e(r['status'].get('only', ''))}</td></tr>")
            p.append(f"<table><caption>{_e(lab)}: e_θ RMSE [deg] (share of base − reference)</caption>"
                     f"<tr><th>case</th>{head}<th>status</th></tr>{''.join(rows)}</table>")
    for f in figs:
        b64 = base64.b64encode(Path(f).read_bytes()).decode()
        p.append(f"<h3>{_e(Path(f).stem)}</h3><img src='data:image/png;base64,{b64}' alt='{_e(Path(f).stem)}'>")
    bad = df[df["status"] != "ok"] if len(df) else df
    if len(bad):
        p.append("<h2>Runs that are not ok</h2><table><tr><th>run</th><th>controller</th><th>status</th><th>message</th></tr>")
        for _, r in bad.head(50).iterrows():
            p.append(f"<tr><td>{r['run']}</td><td>{_e(r['controller'])}</td><td>{_e(r['status'])}</td><td>{_e(r.get('message', ''))}</td></tr>")
        p.append("</table>")
    p.append(f"<h2>Sweep file</h2><pre>{_e(spec.text)}</pre>")
    p.append(f"<h2>Base scenario</h2><pre>{_e(json.dumps(spec.base_scenario.describe(), indent=1, default=str))}</pre>")
    p.append(f"<p>Python {_e(platform.python_version())}; {_e(summary.get('versions', ''))}</p></body></html>")
    return "".join(p)


def write_report(spec, df, out, *, wall_time_s=None, executor="", reused=0) -> dict:
    """Write ``summary.json``, ``figures/`` and ``report.html`` into ``out``; return the summary.

    Parameters
    ----------
    spec : Sweep
        The sweep.
    df : pandas.DataFrame
        Its table.
    out : pathlib.Path
        Output directory.
    wall_time_s : float, optional
        Wall time of the sweep [s].
    executor : str
        How the runs were executed (shown in the report).
    reused : int
        Number of rows reused from a previous run.
    """
    out = Path(out)
    summary = {"kind": spec.kind, "source": spec.source, "runs": int(len(df)), "cases": len(spec.cases),
               "controllers": summarise(spec, df), "wall_time_s": wall_time_s, "executor": executor,
               "reused_rows": int(reused), "window_s": list(spec.window), "duration_s": spec.duration,
               "varied": spec.paths}
    budget = budget_table(spec, df) if spec.kind == "budget" and len(df) else None
    if budget is not None:
        summary["budget"] = budget
    try:
        import numba
        import pandas

        summary["versions"] = f"numpy {np.__version__}, numba {numba.__version__}, pandas {pandas.__version__}"
    except Exception:  # noqa: BLE001
        pass
    figs = draw_figures(spec, df, out / "figures")
    from .._json import jsonable as _jsonable

    from ..sim.store import atomic_write_text

    atomic_write_text(out / "summary.json", json.dumps(_jsonable(summary), indent=2, default=str))
    atomic_write_text(out / "report.html", _html(spec, df, summary, figs, budget))
    return summary
