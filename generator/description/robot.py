"""The robot description's data model: frozen values in SI units, no YAML, no checks.

:class:`RobotDescription` holds the links, the joints in tree order (with their index in
q) and the controller's settling times. It is what every later stage reads; the readers
(:mod:`ctcgen.description.yaml_format`, :mod:`ctcgen.description.urdf`) build it through
:mod:`ctcgen.description.validation`, which alone decides what a valid description is.
"""
from __future__ import annotations

import hashlib
import json
import re
import unicodedata
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

JOINT_TYPES = ("revolute", "prismatic", "fixed")
WORLD = "world"


def c_name(name: str) -> str:
    """The C identifier form of a link or joint name: accents dropped (``ü`` -> ``u``),
    every other character outside ``[A-Za-z0-9_]`` -> ``_``, a leading digit prefixed
    with ``j_``. Python keeps the original names; generated C shows this form."""
    folded = "".join(ch for ch in unicodedata.normalize("NFKD", name)
                     if not unicodedata.combining(ch))
    ident = re.sub(r"[^A-Za-z0-9_]", "_", folded)
    return f"j_{ident}" if ident[0].isdigit() else ident


class InertiaWarning(UserWarning):
    """Inertia that is positive semi-definite but breaks the triangle inequalities."""


class IgnoredWarning(UserWarning):
    """Something in a description that has no effect and is ignored (a fixed URDF
    joint's ``<mimic>``); the message names its place and says why."""


@dataclass(frozen=True)
class Snapped:
    """A joint origin's rpy angle or axis component read as the exact value it is within
    :data:`~ctcgen.core.spatial.ANGLE_SNAP` of (a multiple of pi/2, or 0): ``place``
    (``joint 'elbow'.origin.rpy[0]``), the value as written and as read, ``read_as_text``
    (``pi/2``), and where it is (``path`` when an overlay gave it)."""

    place: str
    written: float
    read_as: float
    read_as_text: str
    line: int = field(default=0, compare=False)
    col: int = field(default=0, compare=False)
    path: str | None = field(default=None, compare=False)

    def line_text(self, source: str) -> str:
        """``robot.urdf:12:5: joint 'elbow'.origin.rpy[0]: written 1.57079632679, read
        as pi/2 (1.5707963267948966, 4.9e-12 off)``."""
        return (f"{self.path or source}:{self.line}:{self.col}: {self.place}: written "
                f"{self.written!r}, read as {self.read_as_text} ({self.read_as!r}, "
                f"{abs(self.written - self.read_as):.2g} off)")


#: SI units per unit of q (rad: revolute, m: prismatic): of the effort, of the inertia
#: that a joint moves, and of a viscous friction coefficient.
UNITS: dict[str, dict[str, str]] = {
    "rad": {"effort": "N m", "inertia": "kg m^2", "viscous": "N m s/rad"},
    "m": {"effort": "N", "inertia": "kg", "viscous": "N s/m"}}


@dataclass(frozen=True)
class Link:
    """A rigid body. Inertia is about the centre of mass, in the link frame [kg m^2]."""

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # ixx, iyy, izz, ixy, ixz, iyz
    line: int = field(default=0, compare=False)

    def inertia_matrix(self) -> np.ndarray:
        """The 3x3 inertia tensor about the COM, link frame [kg m^2]."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class Joint:
    """A joint between ``parent`` and ``child``; ``index`` is its place in q (-1 if fixed)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]  # unit vector in the joint frame
    viscous: float
    coulomb: float
    armature: float
    effort: float  # math.inf when not given
    lower: float  # -math.inf when not given
    upper: float
    velocity: float
    index: int
    line: int = field(default=0, compare=False)

    @property
    def unit(self) -> str:
        """Unit of q for this joint."""
        return "m" if self.type == "prismatic" else "rad"

    @property
    def effort_unit(self) -> str:
        return UNITS[self.unit]["effort"]


@dataclass(frozen=True)
class Controller:
    """Computed-torque gains are derived from these at run time."""

    settling_time: tuple[float, ...]  # s, one per actuated joint
    threshold: float  # settling band as a fraction of the initial error


@dataclass(frozen=True)
class LinkUncertainty:
    """A link whose mass is known to a fraction: the true mass and inertia are the
    description's times a factor in [1 - relative, 1 + relative] (its centre of mass
    unchanged), 0 <= relative < 1."""

    link: str
    relative: float


@dataclass(frozen=True)
class JointUncertainty:
    """A joint whose friction is known to within +-viscous [N m s/rad or N s/m] and
    +-coulomb [N m or N] of the description's."""

    joint: str
    viscous: float
    coulomb: float


@dataclass(frozen=True)
class Payload:
    """An unknown payload held by ``link``: anything from nothing to ``mass`` [kg], a
    rigid body with its centre of mass at ``com`` (link frame [m]) and ``inertia`` about
    it (ixx, iyy, izz, ixy, ixz, iyz [kg m^2], link axes) scaled with its mass."""

    link: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Uncertainty:
    """What the description's ``uncertainty:`` says the model may get wrong, for the robust
    law's bound (:mod:`ctcgen.control.robust`); ``boundary_layer`` its epsilon, None for the
    default. ``line``, ``col``: where the block is (for errors found at build time), in
    ``path`` when an overlay gave it (None: in the description's own file)."""

    links: tuple[LinkUncertainty, ...] = ()
    joints: tuple[JointUncertainty, ...] = ()
    payload: Payload | None = None
    boundary_layer: float | None = None
    line: int = field(default=0, compare=False)
    col: int = field(default=0, compare=False)
    path: str | None = field(default=None, compare=False)


@dataclass(frozen=True)
class RobotDescription:
    """A validated, normalised robot description (SI units).

    ``joints`` is in tree order (depth first from the root, siblings in file
    order) and includes fixed joints; ``actuated`` are the joints of q, in order.
    """

    name: str
    source: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    controller: Controller
    root: str
    #: None: no ``uncertainty:`` (the robust law's bound is zero: it is the plain law)
    uncertainty: Uncertainty | None = None
    #: What the reader left out of the file, one line each (``<visual> x6: geometry, not
    #: dynamics``): the per-format list ``ctcgen check`` shows; not part of the hash.
    ignored: tuple[str, ...] = field(default=(), compare=False)
    #: The URDF the description was read from when that is not ``source`` itself (xacro's
    #: expansion; kept beside the build); not part of the normalised description.
    expanded: str | None = field(default=None, compare=False, repr=False)
    #: The joint origins' angles and axis components read as an exact multiple of pi/2
    #: or 0 (:class:`Snapped`, in file order); hashed (place and values) when not empty.
    snapped: tuple[Snapped, ...] = field(default=(), compare=False)

    @property
    def actuated(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.type != "fixed")

    @property
    def nq(self) -> int:
        return len(self.actuated)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.actuated)

    def link(self, name: str) -> Link:
        return next(lk for lk in self.links if lk.name == name)

    def normalised(self) -> dict[str, Any]:
        """Plain-data form, independent of file layout, comments and line numbers."""
        data = asdict(self)
        data.pop("source")
        data.pop("ignored")
        data.pop("expanded")
        for item in data["links"] + data["joints"]:
            item.pop("line")
        if not data["snapped"]:  # descriptions without snapped values hash as before
            data.pop("snapped")
        else:
            for item in data["snapped"]:
                for key in ("line", "col", "path"):
                    item.pop(key)
        if data["uncertainty"] is None:  # descriptions without one hash as before it existed
            data.pop("uncertainty")
        else:
            data["uncertainty"].pop("line")
            data["uncertainty"].pop("col")
            data["uncertainty"].pop("path")
        return data

    @property
    def sha256(self) -> str:
        """Hash of the normalised description (not of the file bytes)."""
        text = json.dumps(self.normalised(), sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def subtree_links(self, joint: Joint) -> list[str]:
        """Names of the links moved by ``joint``."""
        children: dict[str, list[str]] = {}
        for j in self.joints:
            children.setdefault(j.parent, []).append(j.child)
        out, stack = [], [joint.child]
        while stack:
            name = stack.pop()
            out.append(name)
            stack.extend(children.get(name, []))
        return out


def internal_name(name: str) -> str:
    """The prefix of the internal (CasADi) functions: ``name`` with runs of _ made one and
    a trailing _ dropped, since CasADi refuses such function names (``robot_``,
    ``my__robot``). Those functions are static, so this needs no collision check; it
    is ``name`` itself for every name without such underscores."""
    return re.sub(r"_+", "_", name).strip("_") or "robot"
