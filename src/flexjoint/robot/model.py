"""Elastic-joint robot models (Spong): rigid links from a URDF through Pinocchio, plus J, K, friction.

Symbols (SPEC.md §1): ``q`` link angles [rad], ``theta`` motor angles in link-side units [rad],
``J`` link-side motor inertia [kg m²], ``K`` joint stiffness [Nm/rad], ``tau = K (theta − q)``
joint torque [Nm], ``M(q)`` mass matrix, ``C(q, dq)`` Christoffel-consistent Coriolis matrix,
``g(q)`` gravity torque.

(1) u = J θ̈ + τ + τ_f      (2) τ = M(q) q̈ + C(q, q̇) q̇ + g(q)      (3) τ = K (θ − q)

A :class:`RobotModel` is immutable. ``M``, ``C`` and ``g`` call Pinocchio (the reference); the hot
paths of the simulator and controllers use the numba kernels of :mod:`flexjoint.robot.rbd` on
``model.tree``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np
import pinocchio as pin

from . import rbd
from .description import DescriptionError, read_rigid_model
from .files import RobotFileError, read_robot_file
from .friction import LuGreParams

__all__ = ["RobotModel", "load_robot", "shipped_robots", "DATA_DIR"]

DATA_DIR = Path(__file__).parent / "data"

#: friction kind codes used by the plant kernels
FRICTION_LUGRE = 0
FRICTION_COULOMB_VISCOUS = 1


def _ro(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RobotModel:
    """An elastic-joint robot: rigid multibody + per-joint J, K, friction, limits.

    Attributes
    ----------
    name : str
    n : int
        Number of joints.
    joint_names : tuple of str
    J, K : ndarray (n,)
        Link-side motor inertia [kg m²] and joint stiffness [Nm/rad].
    friction : LuGreParams
        Friction parameters (identified values for a nominal model; true values for a plant).
    friction_kind : ndarray (n,) of int
        0 = LuGre, 1 = Coulomb + viscous (smoothed sign; for comparison).
    tau_max : ndarray (n,)
        Motor torque limit |u| ≤ tau_max [Nm] (inf = none).
    q_min, q_max, q_home : ndarray (n,)
        Joint limits (±inf for a continuous joint) and working posture [rad].
    dq_max : ndarray (n,)
        Link velocity limit [rad/s] (the URDF's, or the robot file's ``velocity_limit``; inf = none).
    joint_kinds : tuple of str
        Per joint, the description file's word (``revolute``, ``continuous``, ``hinge``).
    locked : tuple of (str, float)
        Joints of the description file locked rigid (``robot.locked_joints``, mimic joints) and
        their positions.
    identified_from : str
        The robot whose measurements gave these parameters (``flexjoint identify``), or "".
    tool_joint : int
        Index (0-based) of the joint whose body carries the tool point.
    tool_point : ndarray (3,)
        Tool point in that joint's frame [m].
    tree : rbd.Tree
        Arrays of the rigid-body tree for the numba kernels.
    pin_model : pinocchio.Model
        The rigid part as a Pinocchio model (never mutated).
    default_gains : mapping or None
        The ``[gains]`` table of the robot file (arrays), if any.
    source : str
        Where the model came from (file path, or a description of how it was derived).
    """

    name: str
    n: int
    joint_names: tuple[str, ...]
    J: np.ndarray
    K: np.ndarray
    friction: LuGreParams
    friction_kind: np.ndarray
    tau_max: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    q_home: np.ndarray
    tool_joint: int
    tool_point: np.ndarray
    pin_model: pin.Model = field(repr=False)
    tree: rbd.Tree = field(repr=False)
    default_gains: Mapping[str, np.ndarray] | None = field(default=None, repr=False)
    description: str = ""
    source: str = ""
    payload: float = 0.0
    dq_max: np.ndarray | None = field(default=None, repr=False)
    joint_kinds: tuple = ()
    locked: tuple = ()
    identified_from: str = ""

    def __post_init__(self):
        if self.dq_max is None:
            object.__setattr__(self, "dq_max", _ro(np.full(self.n, np.inf)))
        if not self.joint_kinds:
            object.__setattr__(self, "joint_kinds", ("revolute",) * self.n)

    # -- rigid-body dynamics through Pinocchio (reference implementation) --------------------
    def _data(self):
        return self.pin_model.createData()

    def M(self, q) -> np.ndarray:
        """Mass matrix M(q) [kg m²], shape (n, n).

        Parameters
        ----------
        q : (n,) array_like
            Link angles [rad].
        """
        d = self._data()
        Mu = pin.crba(self.pin_model, d, np.asarray(q, float))
        return np.triu(Mu) + np.triu(Mu, 1).T

    def C(self, q, dq) -> np.ndarray:
        """Christoffel-consistent Coriolis matrix C(q, q̇) [Nm s/rad], shape (n, n).

        Parameters
        ----------
        q : (n,) array_like
            Link angles [rad].
        dq : (n,) array_like
            Link velocities [rad/s].
        """
        d = self._data()
        return pin.computeCoriolisMatrix(self.pin_model, d, np.asarray(q, float), np.asarray(dq, float)).copy()

    def g(self, q) -> np.ndarray:
        """Gravity torque g(q) [Nm], shape (n,).

        Parameters
        ----------
        q : (n,) array_like
            Link angles [rad].
        """
        d = self._data()
        return pin.computeGeneralizedGravity(self.pin_model, d, np.asarray(q, float)).copy()

    def theta_equilibrium(self, q) -> np.ndarray:
        """Motor angle of static equilibrium at link angle q: θ = q + K⁻¹ g(q) [rad].

        Parameters
        ----------
        q : (n,) array_like
            Link angles [rad].
        """
        q = np.asarray(q, float)
        return q + self.g(q) / self.K

    def tool_position(self, q) -> np.ndarray:
        """Tool point in the world frame [m].

        Parameters
        ----------
        q : (n,) array_like
            Link angles [rad].
        """
        d = self._data()
        pin.forwardKinematics(self.pin_model, d, np.asarray(q, float))
        return d.oMi[self.tool_joint + 1].act(self.tool_point).copy()

    # -- variants (new immutable models) -------------------------------------------------------
    def with_payload(self, mass: float, point=None) -> "RobotModel":
        """A model with a point mass ``mass`` [kg] at the tool point (or ``point`` in the tool joint frame).

        Parameters
        ----------
        mass : float
            Payload mass [kg].
        point : (3,) array_like, optional
            Its position in the tool joint frame [m] (default: the tool point).
        """
        if mass < 0:
            raise ValueError(f"payload mass must be >= 0, got {mass}")
        p = self.tool_point if point is None else np.asarray(point, float)
        pm = pin.Model(self.pin_model)
        jid = self.tool_joint + 1
        pm.inertias[jid] = pm.inertias[jid] + pin.Inertia(float(mass), p, np.zeros((3, 3)))
        return replace(
            self,
            pin_model=pm,
            tree=rbd.tree_with_point_mass(self.tree, self.tool_joint, float(mass), p),
            payload=self.payload + float(mass),
            source=f"{self.source} + payload {mass} kg",
        )

    def with_friction(self, friction: LuGreParams) -> "RobotModel":
        """A model with other friction parameters.

        Parameters
        ----------
        friction : LuGreParams
            The new friction parameters.
        """
        if friction.n != self.n:
            raise ValueError(f"friction has {friction.n} joints, robot has {self.n}")
        return replace(self, friction=friction)

    def with_J(self, J) -> "RobotModel":
        """A model with other motor inertias J [kg m²].

        Parameters
        ----------
        J : (n,) array_like
            Motor inertias [kg m², link side], positive.
        """
        J = _ro(J)
        if J.shape != (self.n,) or np.any(J <= 0):
            raise ValueError(f"J must be {self.n} positive values, got {J.tolist()}")
        return replace(self, J=J)

    def with_K(self, K) -> "RobotModel":
        """A model with other joint stiffnesses K [Nm/rad].

        Parameters
        ----------
        K : (n,) array_like
            Joint stiffnesses [N m/rad], positive.
        """
        K = _ro(K)
        if K.shape != (self.n,) or np.any(K <= 0):
            raise ValueError(f"K must be {self.n} positive values, got {K.tolist()}")
        return replace(self, K=K)

    def describe(self) -> dict:
        """JSON-able summary for reports."""
        return {
            "name": self.name,
            "n": self.n,
            "joint_names": list(self.joint_names),
            "J": self.J.tolist(),
            "K": self.K.tolist(),
            "friction": self.friction.to_dict(),
            "tau_max": self.tau_max.tolist(),
            "q_home_deg": np.rad2deg(self.q_home).tolist(),
            "payload_kg": self.payload,
            "source": self.source,
        }


def shipped_robots() -> list[str]:
    """Names of the robots shipped with flexjoint."""
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


def _resolve(name_or_path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if p.is_dir():
            cands = list(p.glob("*.toml"))
            if len(cands) != 1:
                raise RobotFileError(f"{p}: expected exactly one robot .toml in the folder, found {len(cands)}")
            return cands[0]
        if not p.is_file():
            raise RobotFileError(f"{p}: robot file not found")
        return p
    cand = DATA_DIR / f"{name_or_path}.toml"
    if cand.is_file():
        return cand
    raise RobotFileError(
        f"unknown robot {str(name_or_path)!r}: not a shipped robot ({', '.join(shipped_robots())}) "
        "and not a path to a .toml robot file"
    )


def resolve_description_path(urdf: str, base: Path, where: str = "robot.urdf") -> Path:
    """The file a robot file's ``urdf`` names: a path relative to the robot file, or
    ``package://NAME/rest`` (ROS convention) looked up in each folder of ``ROS_PACKAGE_PATH``
    (``<dir>/NAME/rest``) and in the ``share/NAME`` folder of pip-installed ROS-style data packages
    (``cmeel.prefix/share/NAME`` on ``sys.path``, as ``pip install example-robot-data`` installs it).

    Parameters
    ----------
    urdf : str
        The robot file's ``robot.urdf`` value.
    base : Path
        Folder of the robot file.
    where : str
        Prefix of error messages.

    Returns
    -------
    Path

    Raises
    ------
    RobotFileError
        A ``package://`` package that is not found.
    """
    import os
    import sys

    if not urdf.startswith("package://"):
        return (base / urdf).resolve()
    pkg, _, rest = urdf[len("package://"):].partition("/")
    roots = [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    roots += [Path(p) / "cmeel.prefix" / "share" for p in sys.path if p]
    for r in roots:
        cand = r / pkg / rest
        if cand.is_file():
            return cand.resolve()
    hint = " (pip install 'flexjoint[robots]' installs it)" if pkg == "example-robot-data" else ""
    raise RobotFileError(f"{where}: package {pkg!r} of {urdf!r} not found: not in ROS_PACKAGE_PATH nor installed "
                         f"with pip{hint}")


def load_robot(name_or_path) -> RobotModel:
    """Load a shipped robot by name (``"miro3"``, ``"panda"``) or a robot file by path.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped name, a path to ``<name>.toml``, or a folder holding exactly one such file.

    Returns
    -------
    RobotModel

    Raises
    ------
    RobotFileError
        With a message naming the file, the field and the expected value.
    """
    path = _resolve(name_or_path)
    rf = read_robot_file(path)
    fname = path.name
    urdf = resolve_description_path(rf.robot.urdf, path.parent, where=f"{fname}: robot.urdf")
    if not urdf.is_file():
        raise RobotFileError(f"{fname}: robot.urdf names {rf.robot.urdf!r}, which does not exist (looked at {urdf})")
    try:
        rigid = read_rigid_model(urdf, locked_joints=rf.robot.locked_joints,
                                 locked_positions=rf.robot.locked_positions, where=f"{fname}: robot.urdf")
    except DescriptionError as e:
        raise RobotFileError(str(e)) from None
    pm = rigid.model
    pm.gravity = pin.Motion(np.array(rf.robot.gravity, float), np.zeros(3))
    urdf_names = list(rigid.names)
    names = [j.name for j in rf.joints]
    if names != urdf_names:
        locked_names = [x for x, _ in rigid.locked]
        for k, x in enumerate(names):
            if x in locked_names:
                raise RobotFileError(f"{fname}: joints[{k + 1}].name {x!r} is locked (robot.locked_joints); "
                                     "remove its [[joints]] table")
        missing = [x for x in names if x not in urdf_names]
        if missing:
            raise RobotFileError(f"{fname}: joints[{names.index(missing[0]) + 1}].name {missing[0]!r} is not a joint of {rf.robot.urdf} (its movable joints: {urdf_names})")
        extra = [x for x in urdf_names if x not in names]
        hint = (f"; to keep {extra} rigid, add robot.locked_joints = {extra}" if extra else "")
        raise RobotFileError(f"{fname}: joints must list the URDF's movable joints in order {urdf_names}, got {names}{hint}")
    try:
        tree = rbd.tree_from_pinocchio(pm)
    except ValueError as e:
        raise RobotFileError(f"{fname}: {rf.robot.urdf}: {e}") from None
    n = len(names)

    fr = {k: [] for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s")}
    kind = []
    for j in rf.joints:
        f = j.friction
        if f.model == "lugre":
            kind.append(FRICTION_LUGRE)
            vals = dict(f_c=f.f_c, f_l=f.f_l, f_v=f.f_v, sigma0=f.sigma0, sigma1=f.sigma1,
                        f_s=f.f_s if f.f_s is not None else f.f_c, v_s=f.v_s if f.v_s is not None else 0.02)
        else:
            kind.append(FRICTION_COULOMB_VISCOUS)
            vals = dict(f_c=f.f_c, f_l=f.f_l, f_v=f.f_v, sigma0=1.0, sigma1=0.0, f_s=f.f_c, v_s=0.02)
        for k, v in vals.items():
            fr[k].append(v)
    friction = LuGreParams(**fr)

    lo = np.array(rigid.q_min, float)
    hi = np.array(rigid.q_max, float)
    if rf.robot.q_min_deg is not None:
        lo = np.deg2rad(rf.robot.q_min_deg)
    if rf.robot.q_max_deg is not None:
        hi = np.deg2rad(rf.robot.q_max_deg)
    if rf.robot.q_home_deg is not None:
        q_home = np.deg2rad(rf.robot.q_home_deg)
    elif rf.robot.q_home is not None:
        q_home = np.array(rf.robot.q_home, float)
    else:  # 0 where the limits allow it, else the middle of the range
        q_home = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, 0.5 * (np.nan_to_num(lo) + np.nan_to_num(hi)))
    for i in range(n):
        if not lo[i] < hi[i]:
            raise RobotFileError(f"{fname}: joint {i + 1} {names[i]!r}: lower limit {np.rad2deg(lo[i]):.3f} deg is not "
                                 f"below the upper limit {np.rad2deg(hi[i]):.3f} deg (robot.q_min_deg/q_max_deg)")
    bad = np.nonzero((q_home < lo - 1e-12) | (q_home > hi + 1e-12))[0]
    if bad.size:
        i = int(bad[0])
        raise RobotFileError(
            f"{fname}: robot.q_home[{i + 1}] ({names[i]!r}) = {np.rad2deg(q_home[i]):.3f} deg is outside the joint limits "
            f"[{np.rad2deg(lo[i]):.3f}, {np.rad2deg(hi[i]):.3f}] deg"
        )

    tool_joint = n - 1
    tool_point = np.array(rf.robot.tool_point, float)
    if rf.robot.tool_link is not None:
        if not pm.existFrame(rf.robot.tool_link):
            raise RobotFileError(f"{fname}: robot.tool_link {rf.robot.tool_link!r} is not a link of {rf.robot.urdf}")
        fr_ = pm.frames[pm.getFrameId(rf.robot.tool_link)]
        parent = fr_.parentJoint if hasattr(fr_, "parentJoint") else fr_.parent
        tool_joint = int(parent) - 1
        tool_point = fr_.placement.act(tool_point)
        if tool_joint < 0:
            raise RobotFileError(f"{fname}: robot.tool_link {rf.robot.tool_link!r} is fixed to the base")

    J = []
    for k, j in enumerate(rf.joints):
        if j.motor_inertia is not None:
            J.append(j.motor_inertia)  # the TOML wins; an MJCF armature is then not counted at all
        elif rigid.armature[k] > 0:
            J.append(float(rigid.armature[k]))
        else:
            raise RobotFileError(f"{fname}: joints[{k + 1}].motor_inertia is required but missing"
                                 + (f" ({rf.robot.urdf} gives joint {j.name!r} no armature)" if rigid.fmt == "mjcf" else ""))
    tau_max = [j.torque_limit if j.torque_limit is not None else float(rigid.tau_max[k]) for k, j in enumerate(rf.joints)]
    dq_max = [j.velocity_limit if j.velocity_limit is not None else float(rigid.dq_max[k]) for k, j in enumerate(rf.joints)]
    Mh = pin.crba(pm, pm.createData(), np.asarray(q_home, float))
    Mh = np.triu(Mh) + np.triu(Mh, 1).T
    if not np.all(np.linalg.eigvalsh(Mh) > 1e-12 * max(1.0, float(np.abs(Mh).max()))):
        light = [names[i] for i in range(n) if Mh[i, i] <= 1e-12]
        raise RobotFileError(f"{fname}: {rf.robot.urdf}: the mass matrix at q_home is singular"
                             + (f" (no mass or inertia moves with {light}: give their links an <inertial>)" if light else
                                " (give every moving link an <inertial> with mass and inertia)"))

    gains = None
    if rf.gains is not None:
        gains = MappingProxyType({k: _ro(v) for k, v in rf.gains.model_dump().items()})

    return RobotModel(
        name=rf.robot.name,
        n=n,
        joint_names=tuple(names),
        J=_ro(J),
        K=_ro([j.stiffness for j in rf.joints]),
        friction=friction,
        friction_kind=np.array(kind, dtype=np.int64),
        tau_max=_ro(tau_max),
        dq_max=_ro(dq_max),
        joint_kinds=rigid.kinds,
        locked=rigid.locked,
        identified_from=rf.robot.identified_from or "",
        q_min=_ro(lo),
        q_max=_ro(hi),
        q_home=_ro(q_home),
        tool_joint=tool_joint,
        tool_point=_ro(tool_point),
        pin_model=pm,
        tree=tree,
        default_gains=gains,
        description=rf.robot.description,
        source=str(path),
    )
