"""Error budgets (``kind = "budget"``): the differences between a base scenario and a reference,
switched one at a time.

Per difference group of :data:`BUDGET_GROUPS` that the two scenarios do not share, a budget runs
"without" (the base with that group switched to the reference's) and "only" (the reference with
only that group of the base), besides the base and the reference themselves.
"""

from __future__ import annotations

import json

from .vary import get_path

__all__ = ["BUDGET_GROUPS", "budget_cases"]

#: the differences a budget switches one at a time: group -> keys of the scenario table
BUDGET_GROUPS: dict[str, tuple[str, ...]] = {
    "payload": ("payload_kg", "payload_body", "payload_point", "payload_inertia"),
    "motor inertia J": ("J_scale",),
    "friction levels": ("friction",),
    "Stribeck bump": ("stribeck_ratio", "v_s"),
    "sensor quantisation": ("sensors.encoder_quantum", "sensors.torque_quantum"),
    "torque noise": ("sensors.torque_noise_std", "sensors.seed"),
    "derivative filters": ("sensors.derivatives", "sensors.dtheta_cutoff_hz", "sensors.dtau_cutoff_hz"),
    "delay": ("sensors.delay_samples",),
    "torque limit": ("torque_limit",),
    "control rate": ("rate_hz",),
}


def _differs(group: str, a: dict, b: dict) -> bool:
    keys = BUDGET_GROUPS[group]
    if group == "Stribeck bump" and a.get("stribeck_ratio") is None and b.get("stribeck_ratio") is None:
        return False
    if group == "torque noise" and not (get_path(a, "sensors.torque_noise_std") or get_path(b, "sensors.torque_noise_std")):
        return False
    if (group == "derivative filters" and get_path(a, "sensors.derivatives") == "exact"
            and get_path(b, "sensors.derivatives") == "exact"):
        return False
    if group == "payload" and not (a.get("payload_kg") or b.get("payload_kg") or a.get("payload_inertia")
                                   or b.get("payload_inertia")):
        return False
    return any(get_path(a, k) != get_path(b, k) for k in keys)


def _switch(dst: dict, src: dict, group: str) -> dict:
    out = json.loads(json.dumps(dst))
    for k in BUDGET_GROUPS[group]:
        v = get_path(src, k)
        parts = k.split(".")
        tab = out
        for p in parts[:-1]:
            tab = tab.setdefault(p, {})
        if v is None:
            tab.pop(parts[-1], None)
        else:
            tab[parts[-1]] = json.loads(json.dumps(v))
    return out


def budget_cases(base: dict, ref: dict) -> list:
    """Cases of a budget: base, reference, and per difference 'without' (base with that difference
    switched to the reference) and 'only' (reference with only that difference of the base).

    Parameters
    ----------
    base, ref : dict
        The base and the reference scenario (``Scenario.to_dict()``).

    Returns
    -------
    list
        ``(values, scenario dict, {}, {}, label)`` per case, as :attr:`flexjoint.sweep.spec.Sweep.cases`.
    """
    groups = [g for g in BUDGET_GROUPS if _differs(g, base, ref)]
    cases = [((("budget_group", ""), ("budget_case", "base")), base, {}, {}, "base"),
             ((("budget_group", ""), ("budget_case", "reference")), ref, {}, {}, "reference")]
    for g in groups:
        cases.append(((("budget_group", g), ("budget_case", "without")), _switch(base, ref, g), {}, {}, f"without {g}"))
        cases.append(((("budget_group", g), ("budget_case", "only")), _switch(ref, base, g), {}, {}, f"only {g}"))
    return cases
