"""MJCF (MuJoCo's XML) -> :class:`RobotDescription`, through MuJoCo's own compiler.

MJCF means what MuJoCo's compiler makes of it: ``<include>``, ``<default>`` classes,
``childclass``, ``<compiler angle eulerseq inertiafromgeom fusestatic ...>``,
inertias inferred from geoms. So the file is compiled with the ``mujoco`` package
(``MjSpec`` -> ``MjModel``) and the description is read from the compiled model:

- each body is a link; the MuJoCo body frame is the link frame: mass ``body_mass``,
  COM ``body_ipos``, inertia ``R(body_iquat) diag(body_inertia) R(body_iquat)^T``;
- each hinge or slide joint is a revolute or prismatic joint: MuJoCo turns the body
  about ``jnt_axis`` through ``jnt_pos`` (both in the body frame), by ``qpos - qpos0``.
  The description's joint frame is put at that point, ``qpos0`` (the joint's ``ref``)
  folded into its origin, so q is MuJoCo's qpos. A body with several joints becomes a
  chain of massless links (``BODY/JOINT``) and, when the last joint is off the body
  origin, a fixed joint ``BODY/frame`` back to the body frame;
- a body without joints is welded to its parent (a fixed joint ``BODY/weld``);
- ``dof_armature``, ``dof_damping`` (viscous), ``dof_frictionloss`` (Coulomb), the
  range of a limited joint, ``opt.gravity`` (zero when gravity is disabled);
- the effort limit of a joint: its ``actuatorfrcrange``, and each motor that drives it
  alone (``|gear|`` times its force range, or its control range times its gain),
  the smaller of the two ends of a range; the sum when several motors drive it.

Refused, with the element's name and the reason: free and ball joints, tendons that
do anything (they couple joints, or pull on bodies), active equality constraints,
mocap bodies with children. With ``--mimic independent`` a joint equality, a fixed
tendon (one that couples joints only, without armature) and an equality between such
tendons are dropped, each joint its own actuated joint, as a URDF mimic joint is.
Ignored, one warning each: joint springs, gravity compensation, contacts, actuators
that are not motors on one joint, sensors, visuals. A mesh whose file is missing is
replaced by a stand-in, compiled twice at two sizes: if the inertias differ, the
mesh's inertia is needed and the mesh is reported missing.
"""
from __future__ import annotations

import math
import os
import re
import struct
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import DescriptionError, Problem
from ..core.spatial import matmul
from .nodes import FieldReader, Node, check_xml
from .robot import WORLD, IgnoredWarning, RobotDescription
from .validation import describe_nodes

#: MuJoCo's joint types (``mjtJoint``) and what the description makes of them.
_FREE, _BALL, _SLIDE, _HINGE = 0, 1, 2, 3
_KIND = {_SLIDE: "prismatic", _HINGE: "revolute"}
_REFUSED_JOINT = {_FREE: "a free joint (6 dof)", _BALL: "a ball joint (3 dof)"}
#: The extra that names the packages to install.
INSTALL = "pip install 'ctcgen[mjcf]' (or pip install mujoco)"


def _num(x: float) -> str:
    return repr(float(x))


def _quat_matrix(q: Any) -> np.ndarray:
    """The rotation matrix of MuJoCo's unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    if angle == 0.0:
        return np.eye(3)
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * matmul(k, k)


def matrix_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll) (the description's
    convention); the identity gives exact zeros."""
    if np.array_equal(R, np.eye(3)):
        return 0.0, 0.0, 0.0
    s = -float(R[2, 0])
    if abs(s) < 1 - 1e-12:
        return (math.atan2(R[2, 1], R[2, 2]), math.asin(s), math.atan2(R[1, 0], R[0, 0]))
    # gimbal lock (pitch +-pi/2): only roll -+ yaw is defined; put it all in roll
    pitch = math.copysign(math.pi / 2, s)
    return math.atan2(math.copysign(1, s) * R[0, 1], R[1, 1]), pitch, 0.0


# --------------------------------------------------------------------------- compile


def _stand_in_stl(size: float) -> bytes:
    """A binary STL tetrahedron with edges ``size`` [mesh units]: a missing mesh's stand-in."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * size
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    out = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        out += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[i]) for i in f)
        out += b"\0\0"
    return out


def _stand_in_obj(size: float) -> bytes:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * size
    lines = [f"v {a!r} {b!r} {c!r}" for a, b, c in v] + ["f 1 3 2", "f 1 2 4", "f 1 4 3",
                                                        "f 2 3 4"]
    return ("\n".join(lines) + "\n").encode()


def _stand_in_png() -> bytes:
    """A 1x1 grey PNG: a missing texture's or height field's stand-in (no dynamics)."""
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data +
                struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00\x80")) + chunk(b"IEND", b""))


@dataclass(frozen=True)
class _Source:
    text: str
    shown: str
    file: str | None  # the file to compile (includes and assets relative to its folder)


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError:
        return None
    return mujoco


def _compile_error(src: _Source, exc: Exception) -> DescriptionError:
    """MuJoCo's compiler message as one line at its place (``line N`` when it says one)."""
    message = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    message = re.sub(r"^(XML )?Error:\s*", "", message)
    m = re.search(r"\bline (\d+)", message)
    line = int(m.group(1)) if m else 1
    element = re.search(r"Element (?:name )?'([^']*)'", message)
    message = re.sub(r"\s*Element '[^']*'(, id \d+)?, line \d+\s*$", "", message)
    fix = ("fix the model so that MuJoCo compiles it (python -c \"import mujoco; "
           "mujoco.MjModel.from_xml_path('FILE')\" shows the same message)")
    if "opening file" in message or "could not open" in message.lower():
        fix = ("check the path: includes, meshes and textures are found relative to the "
               "model's folder (and <compiler meshdir/texturedir>)" if src.file else
               "from standard input, includes and assets are found relative to the current "
               "folder: run ctcgen in the model's folder, or give the file's path")
    return DescriptionError([Problem(src.shown, line, 1, f"<{element.group(1)}>" if element
                                     else "(mjcf)", f"MuJoCo: {message}", fix)])


def _missing_assets(spec: Any, src: _Source) -> dict[str, str]:
    """Files of meshes, textures and height fields that are not there: name -> kind."""
    base = os.path.dirname(os.path.abspath(src.file)) if src.file else os.getcwd()
    out: dict[str, str] = {}
    for kind, items, folder in (("mesh", spec.meshes, spec.meshdir),
                                ("texture", spec.textures, spec.texturedir),
                                ("hfield", spec.hfields, "")):
        for item in items:
            name = getattr(item, "file", "")
            if not name:
                continue
            path = name if os.path.isabs(name) else os.path.join(base, folder or "", name)
            if not os.path.exists(path):
                out[name] = kind
    return out


def compile_mjcf(text: str, shown: str) -> Any:
    """The ``mujoco.MjModel`` of MJCF ``text`` (read from ``shown`` when that is its file,
    so includes and assets are found beside it). Missing mesh files are stood in for
    when the dynamics do not depend on them (see the module's docstring)."""
    mujoco = _mujoco()
    if mujoco is None:
        raise DescriptionError([Problem(shown, 1, 1, "(mjcf)", "reading MJCF needs the "
                                        "mujoco package, which is not installed", INSTALL)])
    file = shown if os.path.isfile(shown) else None
    src = _Source(text, shown, file)

    def spec(assets: dict[str, bytes] | None = None) -> Any:
        try:
            if src.file is not None:
                return mujoco.MjSpec.from_file(src.file, assets=assets)
            return mujoco.MjSpec.from_string(text, assets=assets)
        except ValueError as exc:
            raise _compile_error(src, exc) from None

    def compiled(assets: dict[str, bytes] | None = None) -> Any:
        s = spec(assets)
        try:
            return s.compile()
        except ValueError as exc:
            raise _compile_error(src, exc) from None

    missing = _missing_assets(spec(), src)
    if not missing:
        return compiled()
    unknown = [n for n, k in missing.items() if k == "mesh" and
               not n.lower().endswith((".stl", ".obj"))]
    if unknown:
        raise DescriptionError([_missing(src, unknown[0], "mesh")])

    def assets(size: float) -> dict[str, bytes]:
        out = {}
        for name, kind in missing.items():
            data = (_stand_in_png() if kind != "mesh" else
                    _stand_in_stl(size) if name.lower().endswith(".stl") else _stand_in_obj(size))
            out[name] = data
            out[os.path.basename(name)] = data
        return out

    one, two = compiled(assets(1.0)), compiled(assets(2.0))
    if not (np.array_equal(one.body_mass, two.body_mass) and
            np.array_equal(one.body_inertia, two.body_inertia) and
            np.array_equal(one.body_ipos, two.body_ipos)):
        body = int(np.flatnonzero((one.body_mass != two.body_mass) |
                                  np.any(one.body_inertia != two.body_inertia, axis=1))[0])
        meshes = [n for n, k in missing.items() if k == "mesh"]
        raise DescriptionError([_missing(src, meshes[0], "mesh",
                                         mujoco.mj_id2name(one, mujoco.mjtObj.mjOBJ_BODY,
                                                           body))])
    return one


def _missing(src: _Source, name: str, kind: str, body: str | None = None) -> Problem:
    line, col = _find(src.text, kind, None, attr_value=name)
    why = (f"body {body!r} takes its inertia from it (inertiafromgeom)" if body else
           "ctcgen stands in only for .stl and .obj meshes")
    return Problem(src.shown, line, col, f"<{kind}>",
                   f"{kind} file {name!r} is missing and {why}",
                   "put the file where <compiler meshdir> says, or give the body an "
                   "<inertial> (then the mesh is not needed)")


def _find(text: str, tag: str, name: str | None, attr_value: str | None = None
          ) -> tuple[int, int]:
    """Line and column of ``<tag ... name="name">`` in the top file (1, 1 when it is not
    there: in an included file, or unnamed)."""
    if tag == "mujoco":
        pattern = r"<mujoco\b"
    elif name:
        pattern = rf"<{tag}\b[^>]*?\bname\s*=\s*[\"']{re.escape(name)}[\"']"
    elif attr_value:
        pattern = rf"<{tag}\b[^>]*?=\s*[\"']{re.escape(attr_value)}[\"']"
    else:
        return 1, 1
    m = re.search(pattern, text)
    if not m:
        return 1, 1
    line = text.count("\n", 0, m.start()) + 1
    return line, m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1


# --------------------------------------------------------------------------- read


def _names(model: Any, kind: Any, count: int, prefix: str) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, kind, i) or f"{prefix}{i}" for i in range(count)]


def _effort_limits(model: Any, joint_names: list[str], shown: str, text: str
                   ) -> tuple[dict[int, float], list[str]]:
    """Per joint id the effort limit (see the module docstring), and what was ignored."""
    import mujoco

    limits: dict[int, float] = {}
    motors: dict[int, float] = {}
    ignored: list[str] = []
    for j in range(model.njnt):
        if model.jnt_actfrclimited[j]:
            lo, hi = model.jnt_actfrcrange[j]
            limits[j] = min(abs(lo), abs(hi))
    names = _names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu, "actuator")
    for a in range(model.nu):
        motor = (model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and
                 model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED and
                 model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE and
                 model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE)
        line, _ = _find(text, "(?:motor|general|position|velocity|intvelocity|damper|"
                        "cylinder|muscle|adhesion)", names[a])
        if not motor:
            ignored.append(f"{shown}:{line}: actuator {names[a]!r}: not a motor on one joint "
                           "(the law computes the effort itself); ignored")
            continue
        j = int(model.actuator_trnid[a, 0])
        gear = abs(float(model.actuator_gear[a, 0]))
        bounds = []
        if model.actuator_forcelimited[a]:
            lo, hi = model.actuator_forcerange[a]
            bounds.append(min(abs(lo), abs(hi)))
        if model.actuator_ctrllimited[a]:
            lo, hi = model.actuator_ctrlrange[a]
            bounds.append(min(abs(lo), abs(hi)) * abs(float(model.actuator_gainprm[a, 0])))
        if bounds:
            motors[j] = motors.get(j, 0.0) + gear * min(bounds)
        else:
            motors[j] = math.inf
    for j, value in motors.items():
        limits[j] = min(limits.get(j, math.inf), value)
    return {j: v for j, v in limits.items() if math.isfinite(v) and v > 0}, ignored


def mjcf_nodes(text: str, shown: str, *, mimic: str = "reject", name: str | None = None
               ) -> tuple[Node, list[str]]:
    """The node tree of a description read from MJCF ``text``, and the lines that say
    what was ignored."""
    import mujoco

    check_xml(text, shown)
    model = compile_mjcf(text, shown)
    bodies = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody, "body")
    joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt, "joint")
    problems: list[Problem] = []
    ignored: list[str] = []

    def at(tag: str, label: str) -> tuple[int, int]:
        return _find(text, tag, label)

    def refuse(tag: str, label: str, field: str, problem: str, fix: str) -> None:
        problems.append(Problem(shown, *at(tag, label), field, problem, fix))

    for j in range(model.njnt):
        if model.jnt_type[j] in _REFUSED_JOINT:
            body = bodies[model.jnt_bodyid[j]]
            refuse("(?:joint|freejoint)", joints[j], f"joint {joints[j]!r}",
                   f"{_REFUSED_JOINT[model.jnt_type[j]]} in body {body!r} is not driven by "
                   "one motor per coordinate; computed-torque control needs a fixed base and "
                   "hinge or slide joints", "remove it (the body is then welded to its "
                   "parent), or replace it by hinge/slide joints")
    tendons = _names(model, mujoco.mjtObj.mjOBJ_TENDON, model.ntendon, "tendon")
    used = {int(model.actuator_trnid[a, 0]) for a in range(model.nu)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON}
    used |= {int(model.eq_obj1id[e]) for e in range(model.neq)
             if model.eq_type[e] == mujoco.mjtEq.mjEQ_TENDON}
    fixed_tendons: set[int] = set()
    for t in range(model.ntendon):
        effects = [what for what, on in (
            ("an actuator drives it", t in used), ("it is limited", model.tendon_limited[t]),
            ("it has stiffness", np.any(model.tendon_stiffness[t] != 0)),
            ("it has damping", np.any(model.tendon_damping[t] != 0)),
            ("it has frictionloss", model.tendon_frictionloss[t] != 0)) if on]
        tag = "(?:fixed|spatial)"
        adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
        fixed = bool(np.all(model.wrap_type[adr:adr + num] == mujoco.mjtWrap.mjWRAP_JOINT))
        if fixed:
            fixed_tendons.add(t)
        armature = bool(np.any(getattr(model, "tendon_armature", np.zeros(model.ntendon))[t]))
        if effects and fixed and not armature and mimic == "independent":
            ignored.append(f"{shown}:{at(tag, tendons[t])[0]}: tendon {tendons[t]!r}: a joint "
                           f"coupling ({', '.join(effects)}); with --mimic independent each "
                           "joint is its own actuated joint")
        elif effects or armature:
            kind = "couples joints" if fixed else "pulls on bodies along a path"
            refuse(tag, tendons[t], f"tendon {tendons[t]!r}",
                   f"the tendon {kind} ({', '.join(effects + ['it has armature'] * armature)}"
                   "); computed-torque control needs every joint actuated on its own",
                   "remove the tendon and what uses it, or drive the joints with motors"
                   + (", or pass --mimic independent to make each joint its own actuated "
                      "joint" if fixed and not armature else ""))
        else:
            ignored.append(f"{shown}:{at(tag, tendons[t])[0]}: tendon {tendons[t]!r}: has no "
                           "effect on the dynamics; ignored")
    equalities = _names(model, mujoco.mjtObj.mjOBJ_EQUALITY, model.neq, "equality")
    for e in range(model.neq):
        if not model.eq_active0[e]:
            continue
        kind = mujoco.mjtEq(model.eq_type[e]).name.removeprefix("mjEQ_").lower()
        # a joint equality, or one between fixed tendons: MuJoCo's mimic joints
        coupling = kind == "joint" or (kind == "tendon" and all(
            t < 0 or t in fixed_tendons for t in (int(model.eq_obj1id[e]),
                                                  int(model.eq_obj2id[e]))))
        if coupling and mimic == "independent":
            ignored.append(f"{shown}:{at(kind, equalities[e])[0]}: equality "
                           f"{equalities[e]!r}: a joint coupling; with --mimic independent "
                           "each joint is its own actuated joint")
            continue
        fix = ("remove the <equality> element" + (", or pass --mimic independent to make each "
               "joint its own actuated joint" if coupling else ""))
        refuse(kind, equalities[e], f"equality {equalities[e]!r}",
               f"a {kind} equality constraint "
               + ("couples joints" if coupling else "closes a kinematic loop or "
                  "constrains the bodies") + "; computed-torque control needs an open chain "
               "of independently actuated joints", fix)
    for b in range(1, model.nbody):
        if model.body_mocapid[b] >= 0 and np.any(model.body_parentid[1:] == b):
            refuse("body", bodies[b], f"body {bodies[b]!r}", "a mocap body with children: "
                   "it moves as the user sets it, not by the dynamics",
                   "remove mocap=\"true\", or move the children elsewhere")
    if not problems and not any(t in _KIND for t in model.jnt_type):
        refuse("mujoco", "", "(mjcf)", "the model has no hinge or slide joint: there is "
               "nothing to actuate", "computed-torque control needs at least one hinge or "
               "slide joint in the <worldbody>")
    if problems:
        raise DescriptionError(problems)

    def node(value: Any, pos: tuple[int, int]) -> Node:
        return Node(value, pos[0], pos[1])

    def mapping(d: dict[str, Node], pos: tuple[int, int]) -> Node:
        return Node(d, pos[0], pos[1], {k: (v.line, v.col) for k, v in d.items()})

    def vec(values: Any, pos: tuple[int, int]) -> Node:
        return node([node(_num(v), pos) for v in values], pos)

    def origin(xyz: Any, R: np.ndarray, pos: tuple[int, int]) -> Node:
        return mapping({"xyz": vec(xyz, pos), "rpy": vec(matrix_rpy(R), pos)}, pos)

    efforts, ignored_actuators = _effort_limits(model, joints, shown, text)
    ignored += ignored_actuators
    link_names = set(bodies[1:])
    links: list[Node] = []
    jnodes: list[Node] = []

    def unique(label: str) -> str:
        out, k = label, 1
        while out in link_names:
            k += 1
            out = f"{label}{k}"
        link_names.add(out)
        return out

    for b in range(1, model.nbody):
        if model.body_mocapid[b] >= 0:
            ignored.append(f"{shown}:{at('body', bodies[b])[0]}: body {bodies[b]!r}: a mocap "
                           "body (set by the user, not part of the dynamics); ignored")
            continue
        pos = at("body", bodies[b])
        parent = WORLD if model.body_parentid[b] == 0 else bodies[model.body_parentid[b]]
        Ri = _quat_matrix(model.body_iquat[b])
        inertia = matmul(matmul(Ri, np.diag(model.body_inertia[b])), Ri.T)
        keys = {"ixx": (0, 0), "iyy": (1, 1), "izz": (2, 2), "ixy": (0, 1), "ixz": (0, 2),
                "iyz": (1, 2)}
        links.append(mapping({
            "name": node(bodies[b], pos), "mass": node(_num(model.body_mass[b]), pos),
            "com": vec(model.body_ipos[b], pos),
            "inertia": mapping({k: node(_num(inertia[i, c]), pos) for k, (i, c) in keys.items()},
                               pos)}, pos))
        if model.body_gravcomp[b]:
            ignored.append(f"{shown}:{pos[0]}: body {bodies[b]!r}: gravcomp (MuJoCo's gravity "
                           "compensation, a passive force; the law computes G itself); ignored")
        # the body frame in the parent frame at qpos0, then its joints in order
        xyz = np.array(model.body_pos[b], float)
        R = _quat_matrix(model.body_quat[b])
        prev = parent
        anchor = np.zeros(3)
        first, count = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        for j in range(first, first + count):
            jpos = at("joint", joints[j])
            p = np.array(model.jnt_pos[j], float)
            axis = np.array(model.jnt_axis[j], float)
            ref = float(model.qpos0[model.jnt_qposadr[j]])
            offset = xyz + R @ (p - anchor) if count else xyz
            Rj = R
            if model.jnt_type[j] == _HINGE:
                Rj = matmul(R, _axis_angle(axis, -ref))
            else:
                offset = offset - ref * (R @ axis)
            last = j == first + count - 1
            child = bodies[b] if last and not p.any() else unique(f"{bodies[b]}/{joints[j]}")
            dof = int(model.jnt_dofadr[j])
            d: dict[str, Node] = {
                "name": node(joints[j], jpos), "type": node(_KIND[model.jnt_type[j]], jpos),
                "parent": node(prev, jpos), "child": node(child, jpos),
                "origin": origin(offset, Rj, jpos), "axis": vec(axis, jpos),
                "armature": node(_num(model.dof_armature[dof]), jpos),
                "friction": mapping({"viscous": node(_num(model.dof_damping[dof]), jpos),
                                     "coulomb": node(_num(model.dof_frictionloss[dof]), jpos)},
                                    jpos)}
            lim: dict[str, Node] = {}
            if model.jnt_limited[j] and model.jnt_range[j, 0] < model.jnt_range[j, 1]:
                lim["lower"] = node(_num(model.jnt_range[j, 0]), jpos)
                lim["upper"] = node(_num(model.jnt_range[j, 1]), jpos)
            if j in efforts:
                lim["effort"] = node(_num(efforts[j]), jpos)
            if lim:
                d["limits"] = mapping(lim, jpos)
            jnodes.append(mapping(d, jpos))
            if model.jnt_stiffness[j]:
                ignored.append(f"{shown}:{jpos[0]}: joint {joints[j]!r}: stiffness (a spring "
                               "to springref; ctcgen's model has none); ignored")
            if child != bodies[b]:
                links.append(mapping({"name": node(child, jpos), "mass": node("0.0", jpos)},
                                     jpos))
            prev, anchor = child, p
            xyz, R = np.zeros(3), np.eye(3)
        if count == 0 or anchor.any():
            label = "weld" if count == 0 else "frame"
            jname = f"{bodies[b]}/{label}"
            jnodes.append(mapping({
                "name": node(jname, pos), "type": node("fixed", pos),
                "parent": node(prev, pos), "child": node(bodies[b], pos),
                "origin": origin(xyz - (anchor if count else 0), R, pos)}, pos))
    if model.ngeom:
        ignored.append(f"{shown}: {model.ngeom} geoms: contacts and visuals are not part of "
                       "the rigid-body model; ignored")
    if model.nsensor:
        ignored.append(f"{shown}: {model.nsensor} sensors; ignored")
    gravity = (np.zeros(3) if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
               else np.array(model.opt.gravity, float))
    top_pos = (1, 1)
    label = name or _c_identifier(_model_name(text) or "robot")
    top = {"name": node(label, top_pos), "gravity": vec(gravity, top_pos),
           "links": node(links, top_pos), "joints": node(jnodes, top_pos)}
    return mapping(top, top_pos), ignored


def _model_name(text: str) -> str:
    m = re.search(r"<mujoco\b[^>]*?\bmodel\s*=\s*[\"']([^\"']*)[\"']", text)
    return m.group(1) if m else ""


def _c_identifier(label: str) -> str:
    ident = re.sub(r"[^A-Za-z0-9_]", "_", label).strip("_") or "robot"
    return ident if not ident[0].isdigit() else f"r_{ident}"


def mjcf_description(text: str, shown: str, *, strict: bool = False, mimic: str = "reject",
                     name: str | None = None, merge: Any = None) -> RobotDescription:
    """A validated description of MJCF ``text`` (``shown`` names it in messages and, when
    it is a file, is compiled so that includes and assets resolve beside it); ``merge``
    (an overlay) changes the node tree first. What was ignored is issued as
    :class:`IgnoredWarning`, one line each."""
    root, ignored = mjcf_nodes(text, shown, mimic=mimic, name=name)
    reader = FieldReader(shown)
    if merge is not None:
        reader.problems += merge(root)
    try:
        desc = describe_nodes(reader, root, shown, strict)
    except DescriptionError as exc:
        raise DescriptionError([_named(p, root) for p in exc.problems]) from None
    for line in ignored:
        warnings.warn(line, IgnoredWarning, stacklevel=2)
    return desc


def _named(p: Problem, root: Node) -> Problem:
    """``joints[3].axis`` -> ``joint 'elbow'.axis``: MJCF elements go by name."""
    import dataclasses

    m = re.match(r"^(links|joints)\[(\d+)\](.*)$", p.field)
    if not m:
        return p
    items = root.value[m.group(1)].value
    index = int(m.group(2))
    label = items[index].value["name"].value if index < len(items) else index
    return dataclasses.replace(p, field=f"{m.group(1)[:-1]} {label!r}{m.group(3)}")


def iter_mjcf_files(folder: str) -> Iterator[str]:
    """The ``.xml`` files under ``folder`` whose root element is ``<mujoco>`` (sorted)."""
    for dirpath, _, files in sorted(os.walk(folder)):
        for f in sorted(files):
            if f.endswith(".xml"):
                path = os.path.join(dirpath, f)
                with open(path, encoding="utf-8", errors="replace") as fh:
                    head = fh.read(4096)
                if re.search(r"<mujoco\b", head):
                    yield path


__all__ = ["compile_mjcf", "iter_mjcf_files", "matrix_rpy", "mjcf_description", "mjcf_nodes"]
