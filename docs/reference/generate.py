"""Write docs/reference/*.md from the file schemas (pydantic models) and the trajectory factories.

    python docs/reference/generate.py          # rewrite the reference pages
    python docs/reference/generate.py --check  # exit 1 if a page is stale or a key undocumented

Every key of every schema (robot, run, scenario and sweep files) must have a line in
:data:`DESCRIPTIONS`; a key without one stops the script (and fails tests/test_reference_docs.py).
Types, defaults and the list of keys come from the schema itself, the trajectory parameters from
the factories' numpydoc docstrings, the controller options from the controllers' option
dataclasses (``ControllerOptions.schema()``), so the pages cannot drift from the code.
"""

from __future__ import annotations

import inspect
import re
import sys
import types
import typing
from pathlib import Path

from pydantic import BaseModel

HERE = Path(__file__).resolve().parent

#: schema keys that are not written by users (set by the loader from another spelling)
INTERNAL = {"run": {"controller.gains_design": "set by `controller.gains = \"robust\"`"}}

DESCRIPTIONS: dict[str, dict[str, str]] = {
    "robot": {
        "robot": "The robot as a whole.",
        "robot.name": "Name used in reports and run ids.",
        "robot.urdf": "The rigid part: a URDF or MJCF file, relative to this file, or `package://NAME/path` "
                      "(looked up in `ROS_PACKAGE_PATH` and pip-installed data packages such as example-robot-data). "
                      "Continuous joints load as revolute joints without position limits; meshes are never loaded.",
        "robot.description": "Free text shown in reports.",
        "robot.tool_link": "Link (frame) carrying the tool point (default: the last joint's body).",
        "robot.tool_point": "Tool point in the tool link's frame [m]; a scenario's payload sits there.",
        "robot.q_home_deg": "Home (working) posture [deg], one per joint; default 0 where the limits allow, "
                            "else the middle of the joint's range.",
        "robot.q_home": "Home posture [rad] (instead of `q_home_deg`).",
        "robot.gravity": "Gravity in the base frame [m/s²].",
        "robot.q_min_deg": "Lower position limits [deg], one per joint (overrides the URDF/MJCF limits; `-inf` for none).",
        "robot.q_max_deg": "Upper position limits [deg], one per joint (overrides the URDF/MJCF limits; `inf` for none).",
        "robot.locked_joints": "Joints of the URDF/MJCF to keep rigid (e.g. gripper fingers): removed with "
                               "Pinocchio's reduced model, their bodies ride on the parent. A mimic joint is locked "
                               "with its master.",
        "robot.locked_positions": "Positions of the locked joints [rad, or m for prismatic], one per entry of "
                                  "`locked_joints`; default 0 (or the nearer limit if 0 is outside them).",
        "robot.identified_from": "Written by `flexjoint identify`: the robot the parameters were identified on. "
                                 "A run whose scenario changes the plant warns that the changes stack on the "
                                 "identified values (use `plant_robot`).",
        "joints": "One `[[joints]]` table per movable joint, in the URDF's order.",
        "joints[].name": "Joint name as in the URDF/MJCF.",
        "joints[].motor_inertia": "Motor inertia J, link side [kg m²] (rotor inertia × gear ratio²). "
                                  "Optional for an MJCF joint with `armature` (then J = armature, counted once).",
        "joints[].stiffness": "Joint stiffness K [Nm/rad].",
        "joints[].torque_limit": "Motor torque limit |u| ≤ torque_limit [Nm] (default: the URDF's effort; none if 0).",
        "joints[].velocity_limit": "Link velocity limit [rad/s] checked on references (default: the URDF's velocity; none if 0).",
        "joints[].friction": "Friction model of the joint (LuGre, or Coulomb + viscous).",
        "joints[].friction.model": "`\"lugre\"` (default) or `\"coulomb_viscous\"` (LuGre with tiny bristles, for comparison).",
        "joints[].friction.f_c": "Coulomb friction level [Nm].",
        "joints[].friction.f_l": "Load-dependent friction coefficient: h = f_c + f_l |τ| [–].",
        "joints[].friction.f_v": "Viscous friction [Nm s/rad].",
        "joints[].friction.sigma0": "LuGre bristle stiffness σ₀ [Nm/rad].",
        "joints[].friction.sigma1": "LuGre bristle damping σ₁ [Nm s/rad].",
        "joints[].friction.f_s": "Stribeck (static) level [Nm] (default f_c: no Stribeck bump).",
        "joints[].friction.v_s": "Stribeck velocity [rad/s] (default 0.02).",
        "gains": "Default cascaded/adaptive gains of the robot (lists, one per joint). Without this table the "
                 "tool designs them (`flexjoint gains`) and checks the run's sampled loop before simulating.",
        "gains.k_I": "Integral gain k_I [Nm/(rad s)].",
        "gains.k_P": "Motor position gain k_P [Nm/rad].",
        "gains.k_D": "Motor velocity gain k_D [Nm s/rad].",
        "gains.kT_over_k": "Torque gain normalised by the stiffness, k_T/K [–].",
        "gains.kS_over_k": "Torque-rate gain normalised by the stiffness, k_S/K [s].",
        "gains.k_q": "Link-side gain K_q [Nm s/rad].",
        "gains.lam": "Λ of the sliding variables [1/s].",
    },
    "run": {
        "robot": "Shipped robot name or path to a robot `.toml` (relative to this file).",
        "plant_robot": "Robot the scenario's plant is built from, if not `robot` (e.g. controllers on an "
                       "identified file, the plant on the robot it was identified on).",
        "scenario": "`paper`, `ideal`, a scenario `.toml` path, or an inline `[scenario]` table (see scenario files).",
        "duration": "Simulated time [s] (default: the trajectory's).",
        "rate_hz": "Control rate [Hz] (default: the scenario's).",
        "store_rate_hz": "Rate of the saved signals [Hz] (0 = every control sample).",
        "window": "Metric window `[t0, t1]` [s] (default: the whole run).",
        "controller": "The controller.",
        "controller.name": "`pid`, `cascaded` or `adaptive`.",
        "controller.options": "Controller options, e.g. `{ model_scale = 0.8 }` (every option: the controller "
                              "options reference).",
        "controller.gains": "Gains (one number per joint or one for all, every one > 0), or `\"robust\"` for the "
                            "sampled-data design. Without gains the robot file's `[gains]` or the tool's design is used.",
        "controller.gains.k_I": "Integral gain [Nm/(rad s)] (pid: k_I).",
        "controller.gains.k_P": "Position gain [Nm/rad] (pid: k_P).",
        "controller.gains.k_D": "Velocity gain [Nm s/rad] (pid: k_D).",
        "controller.gains.k_T": "Torque gain k_T [Nm/rad] (absolute; or `kT_over_k`).",
        "controller.gains.k_S": "Torque-rate gain k_S [Nm s/rad] (absolute; or `kS_over_k`).",
        "controller.gains.kT_over_k": "k_T / K [–].",
        "controller.gains.kS_over_k": "k_S / K [s].",
        "controller.gains.k_q": "Link-side gain K_q [Nm s/rad].",
        "controller.gains.lam": "Λ [1/s].",
        "trajectory": "The reference: a shipped trajectory (`name`, `params`) or a via-point file (`file`).",
        "trajectory.name": "Shipped trajectory (see the trajectory reference).",
        "trajectory.file": "Via-point CSV (`t, q1, q2, ...`) turned into a C⁴ spline.",
        "trajectory.angle_unit": "Unit of the via-point file's angles: `rad` or `deg`.",
        "trajectory.params": "Parameters of the shipped trajectory (SI units; a key ending in `_deg` is in degrees).",
        "sensors": "Overrides of the scenario's sensors (same keys as a scenario's `[sensors]`).",
        "sensors.encoder_quantum": "Encoder resolution on θ [rad].",
        "sensors.torque_noise_std": "White torque-sensor noise, standard deviation [Nm].",
        "sensors.torque_quantum": "Torque-sensor resolution [Nm].",
        "sensors.derivatives": "`filtered` (backward difference + low-pass) or `exact`.",
        "sensors.dtheta_cutoff_hz": "Cut-off of the θ̇ low-pass [Hz].",
        "sensors.dtau_cutoff_hz": "Cut-off of the τ̇ low-pass [Hz].",
        "sensors.delay_samples": "Transport delay of every measurement [control samples].",
        "sensors.seed": "Seed of the sensor noise.",
    },
    "scenario": {
        "name": "Scenario name (default: the file's stem).",
        "description": "Free text shown in reports.",
        "payload_kg": "Point mass added to the plant [kg] (the controllers do not know it).",
        "payload_body": "Body carrying the payload: `\"tool\"` (default), a joint number or a link name.",
        "payload_point": "Payload position in that body's frame [m] (default: the tool point).",
        "payload_inertia": "Payload rotational inertia about its centre [kg m²]: 3×3 or the 3 diagonal values.",
        "J_scale": "True J = J_scale × nominal J (one number or one per joint).",
        "friction": "True friction = factor × nominal, per parameter.",
        "friction.f_c": "Factor on f_c.",
        "friction.f_l": "Factor on f_l.",
        "friction.f_v": "Factor on f_v.",
        "friction.sigma0": "Factor on σ₀.",
        "friction.sigma1": "Factor on σ₁.",
        "stribeck_ratio": "True f_s = stribeck_ratio × true f_c (a Stribeck bump; none if absent).",
        "v_s": "Stribeck velocity of the plant [rad/s].",
        "sensors": "The sensors of the run.",
        "sensors.encoder_quantum": "Encoder resolution on θ [rad].",
        "sensors.torque_noise_std": "White torque-sensor noise, standard deviation [Nm].",
        "sensors.torque_quantum": "Torque-sensor resolution [Nm].",
        "sensors.derivatives": "`filtered` (backward difference + low-pass) or `exact`.",
        "sensors.dtheta_cutoff_hz": "Cut-off of the θ̇ low-pass [Hz].",
        "sensors.dtau_cutoff_hz": "Cut-off of the τ̇ low-pass [Hz].",
        "sensors.delay_samples": "Transport delay of every measurement [control samples].",
        "sensors.seed": "Seed of the sensor noise.",
        "torque_limit": "`true`: |u| ≤ the robot file's torque limits; a number or one per joint [Nm]; `false`: none.",
        "rate_hz": "Control rate [Hz].",
        "delay_declared": "The controllers are told the sensors' delay (as the controller option `delay_samples = \"sensors\"`).",
    },
    "sweep": {
        "kind": "`monte_carlo` (random plants), `grid` (every combination) or `budget` (one difference at a time).",
        "samples": "monte_carlo: number of plants drawn; every controller runs on each.",
        "seed": "Seed of the draws (plant i uses `default_rng([seed, i])`).",
        "base": "The base run: as a run file, without `[controller]`.",
        "base.robot": "Robot name or path.",
        "base.scenario": "Scenario name, path or inline table.",
        "base.duration": "Simulated time [s].",
        "base.rate_hz": "Control rate [Hz].",
        "base.window": "Metric window `[t0, t1]` [s].",
        "base.trajectory": "The reference, as a run file's `[trajectory]` table.",
        "base.sensors": "Sensor overrides, as a run file's `[sensors]`.",
        "controllers": "One `[[controllers]]` table per controller compared.",
        "controllers[].name": "`pid`, `cascaded` or `adaptive`.",
        "controllers[].label": "Legend label.",
        "controllers[].options": "Controller options.",
        "controllers[].gains": "Controller gains, as a run file's `[controller.gains]`.",
        "vary": "What varies: dotted paths into the run (`\"scenario.payload_kg\"`), each a distribution or a list.",
        "vary.dist": "`uniform`, `normal` or `loguniform` (monte_carlo).",
        "vary.low": "Lower bound (uniform, loguniform; grid: linspace start).",
        "vary.high": "Upper bound (uniform, loguniform; grid: linspace end).",
        "vary.mean": "Mean (normal).",
        "vary.std": "Standard deviation (normal).",
        "vary.num": "grid: number of linspace points.",
        "vary.values": "Explicit values (grid), or values to draw from (monte_carlo).",
        "vary.relative": "The value multiplies the base value.",
        "reference": "budget: the scenario the differences are switched from (default `ideal`).",
        "noise_seed": "`per_plant` (each plant its own noise) or `fixed` (one noise for all).",
        "title": "Title of the sweep report.",
    },
}

PAGES = {
    "robot": ("robot-file.md", "Robot file (`<name>.toml`)", "flexjoint.robot.files", "RobotFile",
              "A robot file names the rigid part (URDF/MJCF) and adds what it cannot say: per joint J, K, "
              "limits and friction. Example: `examples/robots/ur5/ur5.toml`."),
    "run": ("run-file.md", "Run file (`flexjoint simulate CONFIG.toml`)", "flexjoint.experiments.config", "SimConfig",
            "One run: robot, scenario, controller, trajectory. Example: `examples/robots/ur5/run.toml`."),
    "scenario": ("scenario-file.md", "Scenario file", "flexjoint.sim.scenario", "ScenarioFile",
                 "How the plant differs from the nominal model, and the sensors. Shipped: `paper`, `ideal`."),
    "sweep": ("sweep-file.md", "Sweep file (`flexjoint sweep FILE.toml`)", "flexjoint.sweep.schema", "SweepFile",
              "Many runs: a base run, the controllers, what varies. Examples: `examples/sweeps/`."),
}


def _models_in(ann):
    if typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    if typing.get_origin(ann) is list:
        return [(m, True) for m, _ in _models_in(typing.get_args(ann)[0])]
    out = []
    for a in typing.get_args(ann) or (ann,):
        if isinstance(a, type) and issubclass(a, BaseModel):
            out.append((a, False))
        for b in typing.get_args(a) or ():
            if isinstance(b, type) and issubclass(b, BaseModel):
                out.append((b, True))
    return out


def _type(ann) -> str:
    """A short, user-facing type string of an annotation."""
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _type(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        parts = [a for a in typing.get_args(ann) if a is not type(None)]
        return " or ".join(dict.fromkeys(_type(a) for a in parts))
    if origin is typing.Literal:
        return " \\| ".join(f"`{v!r}`".replace("'", '"') for v in typing.get_args(ann))
    if origin in (list, tuple):
        args = [a for a in typing.get_args(ann) if a is not Ellipsis]
        inner = _type(args[0]) if args else "value"
        if origin is tuple and len(args) > 1:
            return f"{len(args)} {inner}s"
        return f"list of {inner}s" if not inner.startswith("list") else f"list of ({inner})"
    if origin is dict:
        return "table"
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return "table"
    return {float: "number", int: "integer", str: "string", bool: "boolean"}.get(ann, getattr(ann, "__name__", str(ann)))


def _default(f) -> str:
    if f.is_required():
        return "required"
    d = f.default
    if isinstance(d, BaseModel):
        return "–"
    if d is None:
        return "–"
    if isinstance(d, str):
        return f'`"{d}"`' if d else '`""`'
    if isinstance(d, bool):
        return f"`{str(d).lower()}`"
    if isinstance(d, (list, tuple, dict)) and not d:
        return "`[]`" if not isinstance(d, dict) else "`{}`"
    return f"`{list(d) if isinstance(d, tuple) else d}`"


def schema_rows(model, prefix="", seen=None):
    """``[(key, type, default)]`` of a pydantic model, nested tables flattened with dots
    (``joints[].friction.f_c``); a key of two union tables is listed once."""
    rows, seen = [], {} if seen is None else seen
    for k, f in model.model_fields.items():
        key = prefix + k
        subs = _models_in(f.annotation)
        typ = "table" if subs and not any(lst for _, lst in subs) else (
            "list of tables" if subs else _type(f.annotation))
        if key not in seen:
            seen[key] = len(rows)
            rows.append((key, typ, _default(f)))
        for m, is_list in subs:
            rows += schema_rows(m, key + ("[]." if is_list else "."), seen)
    return rows


def _load(modname, attr):
    import importlib

    return getattr(importlib.import_module(modname), attr)


def undocumented() -> list[str]:
    """Schema keys without a line in :data:`DESCRIPTIONS` (and description keys not in a schema)."""
    out = []
    for page, (_, _, mod, attr, _) in PAGES.items():
        keys = {k for k, _, _ in schema_rows(_load(mod, attr))} - set(INTERNAL.get(page, {}))
        desc = set(DESCRIPTIONS[page])
        out += [f"{page}: {k} (in the schema, not documented)" for k in sorted(keys - desc)]
        out += [f"{page}: {k} (documented, not in the schema)" for k in sorted(desc - keys)]
    return out


def schema_page(page: str) -> str:
    fname, title, mod, attr, intro = PAGES[page]
    rows = schema_rows(_load(mod, attr))
    lines = [f"# {title}", "", "<!-- generated by docs/reference/generate.py from the schema; do not edit -->", "",
             intro, "", "| key | type | default | meaning |", "|---|---|---|---|"]
    for key, typ, default in rows:
        if key in INTERNAL.get(page, {}):
            continue
        lines.append(f"| `{key}` | {typ} | {default} | {_cell(DESCRIPTIONS[page][key])} |")
    return "\n".join(lines) + "\n"


def _cell(text: str) -> str:
    """Text safe in a Markdown table cell."""
    return text.replace("|", "\\|")


def _numpydoc_params(doc: str) -> dict[str, tuple[str, str]]:
    """``{name: (type, description)}`` of a numpydoc Parameters section."""
    m = re.search(r"Parameters\n\s*-+\n(.*?)(?:\n\s*\n\s*(?:Returns|Raises|Notes|Examples|Yields)\n|\Z)", doc, re.S)
    out = {}
    if not m:
        return out
    cur = None
    for line in m.group(1).splitlines():
        if re.match(r"^\S", line):
            head = line.strip()
            names, _, typ = head.partition(" : ")
            cur = [n.strip() for n in names.split(",")]
            for n in cur:
                out[n] = (typ.strip(), "")
        elif cur and line.strip():
            for n in cur:
                t, d = out[n]
                out[n] = (t, (d + " " + line.strip()).strip())
    return out


def trajectory_page() -> str:
    from flexjoint.trajectory import TRAJECTORIES, trajectory_parameters

    lines = ["# Trajectories", "", "<!-- generated by docs/reference/generate.py from the trajectory factories; do not edit -->",
             "", "The `[trajectory]` table of a run file: `name` and `params` (SI units and rad; a key ending in "
             "`_deg` is in degrees, e.g. `a_deg = [10, 20, 20]`). `periodic` and `point_to_point` without "
             "parameters give a motion for any robot: the paper's values for 3 joints, else amplitudes sized "
             "by the robot's home posture and position limits (below). Or `file = \"via.csv\"`: via points "
             "(`t, q1, q2, ...`, `angle_unit = \"rad\"|\"deg\"`) turned into a C⁴ spline.", ""]
    for name in sorted(TRAJECTORIES):
        f = TRAJECTORIES[name]
        doc = inspect.getdoc(f) or ""
        summary = doc.split("\n\n")[0].replace("\n", " ")
        params = _numpydoc_params(doc)
        sig = inspect.signature(f).parameters
        lines += [f"## `{name}`", "", summary, "", "| parameter | type | default | meaning |", "|---|---|---|---|"]
        for p in trajectory_parameters(name):
            if p not in params:
                raise KeyError(f"trajectory {name!r}: parameter {p!r} has no entry in the docstring's Parameters")
            typ, desc = params[p]
            d = sig[p].default
            dd = "–" if d is None or d is inspect.Parameter.empty else f"`{d:g}`" if isinstance(d, float) else f"`{d}`"
            lines.append(f"| `{p}` | {_cell(typ.split(',')[0])} | {dd} | {_cell(desc)} |")
        lines.append("")
    return "\n".join(lines)


def _value(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and v == float("inf"):
        return "`inf`"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, bool):
        return f"`{str(v).lower()}`"
    return f"`{list(v) if isinstance(v, tuple) else v}`"


def _range(e: dict) -> str:
    if "choices" in e:
        return " \\| ".join(f'`"{c}"`' for c in e["choices"])
    if "lo" not in e and "hi" not in e:
        return ""
    lo, hi = e.get("lo"), e.get("hi")
    return (("(" if e.get("lo_open") else "[") + ("" if lo is None else f"{lo:g}") + ", "
            + ("∞)" if hi is None else f"{hi:g}]"))


def controllers_page() -> str:
    """The options of every registered controller, from its option dataclass."""
    from flexjoint.control import controller_class, controller_names

    lines = ["# Controller options", "", "<!-- generated by docs/reference/generate.py from the option dataclasses; "
             "do not edit -->", "",
             "The keys of a run file's `[controller.options]` (and a sweep's `[[controllers]].options`), of "
             "`make_controller(name, model, **options)` and of each controller's options dataclass. The rate is "
             "the run's top-level `rate_hz` in a file. `flexjoint controllers [NAME] [--json]` prints the same.", ""]
    for name in controller_names():
        cls = controller_class(name)
        oc = cls.options_class
        lines += [f"## `{name}` ({oc.__module__}.{oc.__name__})", "",
                  "| option | type | default | unit | range | meaning |", "|---|---|---|---|---|---|"]
        for o, e in oc.schema().items():
            lines.append(f"| `{o}` | {_cell(e['type'])} | {_value(e['default'])} | {e['unit']} | {_range(e)} | "
                         f"{_cell(e['doc'])} |")
        lines.append("")
    return "\n".join(lines)


def pages() -> dict[str, str]:
    """File name → text of every reference page."""
    bad = undocumented()
    if bad:
        raise KeyError("undocumented schema keys (add them to DESCRIPTIONS in docs/reference/generate.py):\n  "
                       + "\n  ".join(bad))
    out = {PAGES[p][0]: schema_page(p) for p in PAGES}
    out["trajectories.md"] = trajectory_page()
    out["controller-options.md"] = controllers_page()
    index = ["# Reference", "", "<!-- generated by docs/reference/generate.py; do not edit -->", "",
             "Every key of every file, generated from the schemas (`python docs/reference/generate.py`).", ""]
    index += [f"- [{PAGES[p][1]}]({PAGES[p][0]})" for p in PAGES] + ["- [Trajectories](trajectories.md)",
                                                        "- [Controller options](controller-options.md)", ""]
    out["index.md"] = "\n".join(index)
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    check = "--check" in argv
    stale = []
    for name, text in pages().items():
        p = HERE / name
        if check:
            if not p.is_file() or p.read_text() != text:
                stale.append(name)
        else:
            p.write_text(text)
    if stale:
        print("stale reference pages (run python docs/reference/generate.py): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
