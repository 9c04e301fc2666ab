"""The rigid part of a robot file: a URDF or MJCF file as Pinocchio reads it, made an n-joint arm.

flexjoint models every joint as an elastic revolute joint with one angle ``q_i`` (``nq = nv = n``).
:func:`read_rigid_model` turns a description file into such a model, as the file is shipped:

* **continuous** joints (URDF ``type="continuous"``; Pinocchio would give them two
  coordinates, cos and sin) load as revolute joints without position limits (±inf);
* **locked** joints (``robot.locked_joints``, optionally at ``robot.locked_positions``; default
  position: 0, or the nearer limit if 0 is outside them) are removed with Pinocchio's reduced
  model (``buildReducedModel``): their bodies become rigid parts of the parent body;
* **mimic** joints (URDF ``<mimic joint="master"/>``) are locked with their master, at
  ``multiplier · q_master + offset``; a mimic joint whose master stays movable is refused
  (flexjoint's joints are independent and elastic);
* **prismatic**, **floating**, **planar** (MJCF: slide, free, ball) joints are refused with the
  hint to lock them;
* **fixed** joints merge bodies (Pinocchio does that);
* meshes are never loaded (only the kinematic and inertial data are read), so a URDF whose
  ``package://`` meshes are missing loads;
* an **MJCF** file (``.xml``/``.mjcf``, root ``<mujoco>``) is read by Pinocchio's MJCF parser;
  its joint ``armature`` is returned separately (:attr:`RigidModel.armature`) and removed from
  the Pinocchio model, so that it is counted once: as the motor inertia J of a joint whose
  ``[[joints]]`` table has no ``motor_inertia``.

Messages use the words of the file (continuous, prismatic, fixed, hinge, slide), never
Pinocchio's class names.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["RigidModel", "read_rigid_model", "DescriptionError", "joint_kind"]


class DescriptionError(ValueError):
    """A URDF/MJCF file cannot be made an n-joint revolute arm; the message says why and what to do."""


#: Pinocchio joint class → the word a URDF/MJCF user knows
_KIND = {
    "JointModelRX": "revolute", "JointModelRY": "revolute", "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelRUBX": "continuous", "JointModelRUBY": "continuous", "JointModelRUBZ": "continuous",
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelPX": "prismatic", "JointModelPY": "prismatic", "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
    "JointModelFreeFlyer": "floating", "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical (ball)", "JointModelSphericalZYX": "spherical (ball)",
    "JointModelTranslation": "translation", "JointModelComposite": "composite",
    "JointModelHelicalX": "helical", "JointModelHelicalY": "helical", "JointModelHelicalZ": "helical",
    "JointModelHelicalUnaligned": "helical", "JointModelUniversal": "universal",
}
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}


def joint_kind(shortname: str) -> str:
    """The user's word for a Pinocchio joint class (``JointModelRUBZ`` → ``continuous``).

    Parameters
    ----------
    shortname : str
        Pinocchio's ``JointModel.shortname()`` (e.g. ``JointModelRZ``).
    """
    return _KIND.get(shortname, "unsupported")


@dataclass(frozen=True, eq=False)
class RigidModel:
    """A Pinocchio model with n revolute joints (``nq = nv = n``) and what the file said about them.

    Attributes
    ----------
    model : pinocchio.Model
        The rigid arm (never mutated after construction; armature 0).
    names : tuple of str
        Movable joint names, in the model's order.
    kinds : tuple of str
        Per joint, the file's word: ``"revolute"``, ``"continuous"`` (URDF) or ``"hinge"`` (MJCF).
    q_min, q_max : ndarray (n,)
        Position limits [rad] (±inf for continuous or unlimited joints).
    dq_max, tau_max : ndarray (n,)
        Velocity [rad/s] and effort [Nm] limits of the file (inf where absent or 0).
    armature : ndarray (n,)
        MJCF joint armature [kg m²] (0 for a URDF).
    locked : tuple of (str, float)
        Locked joints and their positions [rad or m], including mimic joints locked with their master.
    fmt : str
        ``"urdf"`` or ``"mjcf"``.
    """

    model: pin.Model
    names: tuple
    kinds: tuple
    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    tau_max: np.ndarray
    armature: np.ndarray
    locked: tuple
    fmt: str


def _is_mjcf(path: Path) -> bool:
    if path.suffix.lower() in (".mjcf",):
        return True
    if path.suffix.lower() == ".urdf":
        return False
    try:
        for _, el in ET.iterparse(str(path), events=("start",)):
            return el.tag == "mujoco"
    except ET.ParseError:
        return False
    return False


def _urdf_text(path: Path, where: str):
    """URDF text with continuous joints made revolute; returns (xml, continuous names, mimic map)."""
    try:
        tree = ET.parse(str(path))
    except ET.ParseError as e:
        raise DescriptionError(f"{where}: {path.name} is not valid XML: {e}") from None
    root = tree.getroot()
    if root.tag != "robot":
        raise DescriptionError(f"{where}: {path.name} is neither a URDF (root <robot>) nor an MJCF file "
                               f"(root <mujoco>); its root element is <{root.tag}>")
    continuous, mimic = [], {}
    for j in root.iter("joint"):
        if j.get("type") is None:  # <joint> inside <transmission>
            continue
        name = j.get("name")
        if j.get("type") == "continuous":
            continuous.append(name)
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = ET.SubElement(j, "limit", {"effort": "0", "velocity": "0"})
            lim.set("lower", "-1e6")
            lim.set("upper", "1e6")
        m = j.find("mimic")
        if m is not None and j.get("type") != "fixed":
            mimic[name] = (m.get("joint"), float(m.get("multiplier", 1.0)), float(m.get("offset", 0.0)))
    return ET.tostring(root, encoding="unicode"), set(continuous), mimic


def _default_lock_position(lo: float, hi: float) -> float:
    return float(min(max(0.0, lo), hi))


def read_rigid_model(path, *, locked_joints=(), locked_positions=None, where: str = "robot.urdf") -> RigidModel:
    """Read a URDF or MJCF file as an arm of revolute joints (rules in the module docstring).

    Parameters
    ----------
    path : str or Path
        The URDF or MJCF file.
    locked_joints : sequence of str
        Joints to lock (any kind: revolute, continuous, prismatic).
    locked_positions : sequence of float, optional
        Their positions [rad, or m for prismatic]; default 0 clipped into the joint's limits.
    where : str
        Prefix of error messages (e.g. ``"ur5.toml: robot.urdf"``).

    Returns
    -------
    RigidModel

    Raises
    ------
    DescriptionError
        A joint kind that cannot be elastic and is not locked, an unknown locked joint, a mimic
        joint with a movable master, a file Pinocchio cannot read.
    """
    path = Path(path)
    locked_joints = list(locked_joints)
    if locked_positions is not None and len(locked_positions) != len(locked_joints):
        raise DescriptionError(f"{where}: robot.locked_positions must have {len(locked_joints)} entries "
                               f"(one per locked joint), got {len(locked_positions)}")
    mjcf = _is_mjcf(path)
    continuous, mimic = set(), {}
    try:
        if mjcf:
            full = pin.buildModelFromMJCF(str(path))
        else:
            xml, continuous, mimic = _urdf_text(path, where)
            full = pin.buildModelFromXML(xml)
    except DescriptionError:
        raise
    except Exception as e:  # pinocchio raises generic errors
        raise DescriptionError(f"{where}: {path.name} could not be read as {'MJCF' if mjcf else 'URDF'}: {e}") from None
    names = [full.names[i] for i in range(1, full.njoints)]
    known = set(names)
    for k, nm in enumerate(locked_joints):
        if nm not in known:
            raise DescriptionError(f"{where}: robot.locked_joints[{k + 1}] {nm!r} is not a movable joint of {path.name} "
                                   f"(its movable joints: {names})")
    # mimic joints follow their master: locked with it, refused if the master stays movable
    lock = dict(zip(locked_joints, locked_positions if locked_positions is not None else [None] * len(locked_joints)))
    for nm, (master, mult, off) in mimic.items():
        if nm in lock and master in lock:
            continue
        if master in lock:
            jid = full.getJointId(master)
            lo, hi = float(full.lowerPositionLimit[full.idx_qs[jid]]), float(full.upperPositionLimit[full.idx_qs[jid]])
            qm = lock[master] if lock[master] is not None else _default_lock_position(lo, hi)
            lock[nm] = mult * qm + off
        else:
            raise DescriptionError(
                f"{where}: joint {nm!r} mimics {master!r} (moves with it); flexjoint's joints are independent "
                f"and elastic: lock both with robot.locked_joints = [{master!r}, {nm!r}]")
    # every movable joint left must be revolute
    for i in range(1, full.njoints):
        nm = full.names[i]
        if nm in lock:
            continue
        sn = full.joints[i].shortname()
        if sn in _REVOLUTE:
            continue
        kind = joint_kind(sn)
        if mjcf:
            kind = {"prismatic": "slide", "floating": "free", "spherical (ball)": "ball"}.get(kind, kind)
        if kind == "continuous":  # (an MJCF never gives one; a URDF's were made revolute above)
            continue
        raise DescriptionError(
            f"{where}: joint {nm!r} is {kind}; flexjoint models revolute"
            f"{'' if mjcf else ' and continuous'} elastic joints only: lock it with robot.locked_joints = "
            f"[{nm!r}]" + (" (a floating base cannot be locked: give a fixed-base arm)" if kind in ("floating", "free") else ""))
    # lock (reduced model), in the full model's configuration
    q_ref = pin.neutral(full)
    lock_ids = []
    locked = []
    for nm, pos in lock.items():
        jid = full.getJointId(nm)
        iq = full.idx_qs[jid]
        lo, hi = float(full.lowerPositionLimit[iq]), float(full.upperPositionLimit[iq])
        if full.nqs[jid] != 1:
            if pos is not None:
                raise DescriptionError(f"{where}: robot.locked_positions: joint {nm!r} has more than one coordinate; "
                                       "it can only be locked at its neutral position (leave its entry out)")
            locked.append((nm, float("nan")))
        else:
            p = _default_lock_position(lo, hi) if pos is None else float(pos)
            if nm not in continuous and not (lo - 1e-12 <= p <= hi + 1e-12):
                raise DescriptionError(f"{where}: robot.locked_positions: {nm!r} = {p:g} is outside its limits "
                                       f"[{lo:g}, {hi:g}]")
            q_ref[iq] = p
            locked.append((nm, p))
        lock_ids.append(jid)
    pm = pin.buildReducedModel(full, sorted(lock_ids), q_ref) if lock_ids else full
    if pm.njoints <= 1:
        raise DescriptionError(f"{where}: no movable joint left after locking {[n for n, _ in locked]}")
    n = pm.njoints - 1
    kinds, lo, hi = [], np.array(pm.lowerPositionLimit, float), np.array(pm.upperPositionLimit, float)
    for i in range(1, pm.njoints):
        nm = pm.names[i]
        if nm in continuous:
            kinds.append("continuous")
            lo[i - 1], hi[i - 1] = -math.inf, math.inf
        else:
            kinds.append("hinge" if mjcf else "revolute")
    armature = np.array(pm.armature, float).copy() if mjcf else np.zeros(n)
    pm.armature = np.zeros(pm.nv)  # counted once: as J (see module docstring)

    def lim(v):
        v = np.array(v, float)
        return np.where((v > 0) & np.isfinite(v), v, math.inf)

    return RigidModel(model=pm, names=tuple(pm.names[i] for i in range(1, pm.njoints)), kinds=tuple(kinds),
                      q_min=lo, q_max=hi, dq_max=lim(pm.velocityLimit), tau_max=lim(pm.effortLimit),
                      armature=armature, locked=tuple(locked), fmt="mjcf" if mjcf else "urdf")
