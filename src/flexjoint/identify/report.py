"""Outputs of identification: ``identified.toml`` (+ URDF), ``identification.json``, plots, ``report.html``.

``identified.toml`` is a robot file (:mod:`flexjoint.robot.files` schema, loads with
``load_robot``). Its URDF is a copy of the original with the identified inertial parameters: for
each movable joint the child link gets the body's identified mass, centre of mass and inertia
(about the COM) and the links rigidly fixed to it lose theirs (Pinocchio merges them into that
body, so the body's parameters are the identified ones exactly — checked after writing).
Friction values that could not be identified keep the robot file's value; the JSON says which.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..robot import rbd

__all__ = ["write_identified_robot", "write_json", "write_report", "jsonable"]


def jsonable(o):
    """NaN/inf → None, numpy → Python, recursively.

    Parameters
    ----------
    o : object
        A value made of dicts, lists, tuples, numpy arrays and scalars.
    """
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        o = float(o)
        return o if math.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def write_json(path, data) -> Path:
    """Write JSON (NaN → null), atomically.

    Parameters
    ----------
    path : str or pathlib.Path
        Output file.
    data : object
        JSON-able data (numpy values and NaN are converted by :func:`jsonable`).
    """
    from ..sim.store import atomic_write_text

    return atomic_write_text(Path(path), json.dumps(jsonable(data), indent=2))


def _tv(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_tv(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_tv(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return json.dumps(str(v))


def _body_inertial(p):
    """(mass, com (3,), inertia about the COM (3, 3)) of 10 parameters about the joint origin."""
    m = float(p[0])
    c = np.asarray(p[1:4]) / m
    Io = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    Ic = Io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    return m, c, Ic


def write_identified_robot(model, out_dir, *, pi=None, friction: dict | None = None, J=None,
                           name_suffix="_identified") -> Path:
    """Write ``out_dir/identified.toml`` (+ ``<robot>_identified.urdf``) and check that it loads.

    Parameters
    ----------
    model : RobotModel
        The robot the identification started from (loaded from a robot file).
    out_dir : path
    pi : ndarray (10n,), optional
        Identified inertial parameters (default: the model's own, payload included).
    friction : dict, optional
        ``{"f_c": [...], "f_l": ..., "f_v", "sigma0", "sigma1", "f_s", "v_s"}`` per joint; a
        None/NaN entry keeps the model's value.
    J : array_like (n,), optional
        Identified motor inertias (None/NaN entries keep the model's).
    name_suffix : str
        Appended to the robot's name for the written files (default ``"_identified"``).

    Returns
    -------
    Path of ``identified.toml``.
    """
    from .. import load_robot
    from ..robot.files import read_robot_file

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    src = Path(model.source.split(" + ")[0])
    rf = read_robot_file(src)
    raw = tomllib.loads(src.read_text())
    urdf_src = (src.parent / rf.robot.urdf).resolve()
    n = model.n
    pi = np.asarray(rbd.tree_params(model.tree) if pi is None else pi, float)
    tree = ET.parse(urdf_src)
    root = tree.getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = {l.get("name"): l for l in root.findall("link")}
    children = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    for i, jn in enumerate(model.joint_names):
        child = joints[jn].find("child").get("link")
        # links fixed to the child are merged into the body by Pinocchio: remove their inertials
        stack = [child]
        while stack:
            ln = stack.pop()
            for cj in children.get(ln, []):
                if cj.get("type") == "fixed":
                    cl = cj.find("child").get("link")
                    for el in links[cl].findall("inertial"):
                        links[cl].remove(el)
                    stack.append(cl)
        lk = links[child]
        for el in lk.findall("inertial"):
            lk.remove(el)
        m, c, Ic = _body_inertial(pi[10 * i:10 * i + 10])
        inert = ET.SubElement(lk, "inertial")
        ET.SubElement(inert, "origin", xyz=" ".join(repr(float(x)) for x in c), rpy="0 0 0")
        ET.SubElement(inert, "mass", value=repr(float(m)))
        ET.SubElement(inert, "inertia", ixx=repr(float(Ic[0, 0])), ixy=repr(float(Ic[0, 1])), ixz=repr(float(Ic[0, 2])),
                      iyy=repr(float(Ic[1, 1])), iyz=repr(float(Ic[1, 2])), izz=repr(float(Ic[2, 2])))
    urdf_name = f"{model.name}{name_suffix}.urdf"
    tree.write(out_dir / urdf_name, encoding="unicode" if False else "utf-8", xml_declaration=True)

    rob = dict(raw["robot"])
    rob["urdf"] = urdf_name
    rob["name"] = f"{model.name}{name_suffix}"
    rob["description"] = f"{model.name} with identified parameters (flexjoint identify)"
    rob["identified_from"] = getattr(model, "identified_from", "") or model.name
    lines = ["# written by `flexjoint identify`: identified parameters (see identification.json)", "[robot]"]
    for k, v in rob.items():
        lines.append(f"{k} = {_tv(v)}")
    fr0 = model.friction
    J0 = np.asarray(model.J)
    for i, jraw in enumerate(raw["joints"]):
        jd = dict(jraw)
        if J is not None and J[i] is not None and np.isfinite(J[i]):
            jd["motor_inertia"] = float(J[i])
        f = dict(jd["friction"])
        if friction is not None:
            vals = {}
            for key in ("f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s"):
                v = friction.get(key, [None] * n)[i] if key in friction else None
                if v is None or not np.isfinite(v):
                    v = float(getattr(fr0, key)[i])
                vals[key] = float(v)
            f = {"model": "lugre", **vals}
        jd["friction"] = f
        lines.append("")
        lines.append("[[joints]]")
        for k, v in jd.items():
            lines.append(f"{k} = {_tv(v)}")
    if "gains" in raw:
        lines.append("")
        lines.append("[gains]")
        for k, v in raw["gains"].items():
            lines.append(f"{k} = {_tv(v)}")
    from ..sim.store import atomic_write_text

    path = atomic_write_text(out_dir / "identified.toml", "\n".join(lines) + "\n")
    # check: it loads and carries exactly the identified parameters
    m2 = load_robot(path)
    err = float(np.max(np.abs(np.asarray(rbd.tree_params(m2.tree)) - pi)))
    if err > 1e-8 * max(1.0, float(np.max(np.abs(pi)))):
        raise RuntimeError(f"identified.toml: the written URDF does not reproduce the identified parameters "
                           f"(max error {err:.3g})")
    del J0
    return path


# --------------------------------------------------------------------------------------------
def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode()


def friction_figures(out_dir, result) -> list[tuple[str, Path]]:
    """Stribeck curves with the binned steady-state data, and residual traces; PNG files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    n = len(result.joints)
    fig, ax = plt.subplots(1, n, figsize=(4.2 * n, 3.4), squeeze=False)
    for i, j in enumerate(result.joints):
        a = ax[0, i]
        c = j.curve
        v = np.array(c.get("v", []))
        if v.size:
            order = np.argsort(v)
            a.errorbar(v[order], np.array(c["tau_f"])[order], yerr=np.array(c["tau_f_std"])[order], fmt="o", ms=3,
                       label="steady data (median ± std)")
            a.plot(v[order], np.array(c["model"])[order], "-", label="identified model")
        a.set_xscale("symlog", linthresh=0.01)
        a.set_xlabel("motor velocity [rad/s]")
        a.set_ylabel("tau_f [Nm]")
        a.set_title(f"joint {i + 1}: Stribeck curve")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    p = Path(out_dir) / "friction_stribeck.png"
    _savefig(fig, p)
    figs.append(("Stribeck curves: steady-state friction against motor velocity", p))
    plt.close(fig)
    fig, ax = plt.subplots(n, 1, figsize=(10, 2.3 * n), squeeze=False, sharex=True)
    for i, j in enumerate(result.joints):
        tr = j.residual_trace
        t = np.array(tr["t"])
        a = ax[i, 0]
        a.plot(t, np.array(tr["y"]) - np.array(tr["model"]), lw=0.6)
        a.set_ylabel(f"residual {i + 1} [Nm]")
        a.grid(True, alpha=0.3)
    ax[-1, 0].set_xlabel("t [s] (first log)")
    p = Path(out_dir) / "friction_residuals.png"
    _savefig(fig, p)
    figs.append(("Residuals y − model of u − τ = Jθ̈ + τ_f", p))
    plt.close(fig)
    return figs


def rigid_figures(out_dir, result) -> list[tuple[str, Path]]:
    """Measured vs predicted torque on the validation part (identified and nominal)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.traces
    t = np.array(tr["t"])
    n = len(tr["tau"])
    fig, ax = plt.subplots(n, 1, figsize=(10, 1.9 * n), squeeze=False, sharex=True)
    for i in range(n):
        a = ax[i, 0]
        a.plot(t, tr["tau"][i], "k", lw=0.8, label="measured")
        a.plot(t, tr["identified"][i], lw=0.8, label="identified")
        a.plot(t, tr["nominal"][i], lw=0.8, ls="--", label="nominal")
        a.set_ylabel(f"tau{i + 1} [Nm]")
        a.grid(True, alpha=0.3)
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[-1, 0].set_xlabel("t [s]")
    p = Path(out_dir) / "rigid_validation.png"
    _savefig(fig, p)
    plt.close(fig)
    return [(f"Joint torque on the {result.validation['on']}", p)]


def _savefig(fig, path: Path) -> None:
    """``savefig`` into a temporary sibling, then rename (a reader never sees half a file)."""
    import os

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        fig.savefig(tmp, format=path.suffix[1:], dpi=100, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_report(out_dir, title: str, data: dict, figures) -> Path:
    """A self-contained ``report.html``: the JSON's main tables and the figures (embedded).

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Directory the report is written into.
    title : str
        Title of the page.
    data : dict
        The contents of ``identification.json``.
    figures : iterable of (str, pathlib.Path)
        Caption and PNG file of each figure (embedded in the page).
    """
    out_dir = Path(out_dir)
    parts = [f"<h1>{html.escape(title)}</h1>"]
    fr = data.get("friction")
    if fr:
        keys = [k for k in ("J", "f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s") if k in fr]
        n = len(fr[keys[0]])
        se = data.get("friction_se", {})
        rows = "".join(
            "<tr><td>" + k + "</td>" + "".join(
                f"<td>{'not identifiable' if fr[k][i] is None else f'{fr[k][i]:.5g}'}"
                f"{'' if not se.get(k) or se[k][i] is None else f' ± {se[k][i]:.2g}'}</td>" for i in range(n))
            + "</tr>" for k in keys)
        parts.append("<h2>Friction (motor side, link-side units)</h2><table border=1 cellpadding=3><tr><th>param</th>"
                     + "".join(f"<th>joint {i + 1}</th>" for i in range(n)) + "</tr>" + rows + "</table>")
    val = data.get("validation")
    if val:
        n = len(val["nrmse_per_joint"])
        parts.append(f"<h2>Torque prediction ({html.escape(val['on'])})</h2><table border=1 cellpadding=3>"
                     "<tr><th>NRMSE</th>" + "".join(f"<th>joint {i + 1}</th>" for i in range(n)) + "</tr>")
        for lab, key in (("identified", "nrmse_per_joint"), ("nominal", "nominal_nrmse_per_joint"),
                         ("base parameters", "base_nrmse_per_joint")):
            if key in val:
                parts.append(f"<tr><td>{lab}</td>" + "".join(
                    f"<td>{'—' if v is None else f'{100 * v:.3g} %'}</td>" for v in val[key]) + "</tr>")
        parts.append("</table>")
    notes = data.get("notes") or []
    if notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(str(x))}</li>" for x in notes) + "</ul>")
    for cap, p in figures:
        b64 = base64.b64encode(Path(p).read_bytes()).decode()
        parts.append(f"<figure><img src='data:image/png;base64,{b64}' style='max-width:100%'>"
                     f"<figcaption>{html.escape(cap)}</figcaption></figure>")
    parts.append("<h2>identification.json</h2><pre>" + html.escape(json.dumps(
        {k: v for k, v in jsonable(data).items() if k not in ("curves",)}, indent=1)[:20000]) + "</pre>")
    doc = ("<!doctype html><html><head><meta charset='utf-8'><title>" + html.escape(title) + "</title></head><body "
           "style='font-family:sans-serif;max-width:1100px;margin:auto'>" + "\n".join(parts) + "</body></html>")
    from ..sim.store import atomic_write_text

    return atomic_write_text(out_dir / "report.html", doc)
