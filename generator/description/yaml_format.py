"""The YAML description format: text -> :class:`RobotDescription`, and back.

The text is read by :mod:`ctcgen.description.nodes` and checked by
:mod:`ctcgen.description.validation`;
every later stage sees floats in SI units, joints in tree order with their indices,
and nothing else.

File format (see ``docs/description.md``)::

    name: pendulum                  # C identifier, prefixes every generated symbol
    gravity: [0, 0, -9.81]          # m/s^2, world frame (default)
    links:
      - name: rod
        mass: 1.0                   # kg
        com: [0, 0, -0.5]           # m, link frame
        inertia: {ixx: 0.02, iyy: 0.02, izz: 0.0}   # kg m^2 about the COM, link frame
    joints:
      - name: hinge
        type: revolute              # revolute | prismatic | fixed
        parent: world               # a link name or world
        child: rod
        origin: {xyz: [0, 0, 0], rpy: [0, 0, 0]}     # m, rad (URDF conventions)
        axis: [0, 1, 0]             # any non-zero vector, normalised
        friction: {viscous: 0.0, coulomb: 0.0}       # N m s/rad, N m (N s/m, N)
        armature: 0.0               # kg m^2 (kg), added to M's diagonal
        limits: {effort: 20, lower: -pi, upper: pi, velocity: 10}
    controller:
      settling_time: 1.0            # s, one value or one per joint
      threshold: 0.02               # settling band, fraction of the initial error

Numbers may be written as restricted arithmetic (``0.5*0.3**2``, ``pi/2``).
"""
from __future__ import annotations

import json
import math
from collections.abc import Callable

from ..core.errors import Problem
from .dh import dh_description, dh_nodes, is_dh
from .nodes import FieldReader, Node, compose_document
from .robot import WORLD, RobotDescription
from .validation import describe_nodes


def to_yaml(desc: RobotDescription, header: str = "") -> str:
    """The description as YAML that loads back to an equal description (floats are
    written with repr, so they round-trip exactly)."""
    def num(x: float) -> str:
        return repr(float(x))

    def vec(v: tuple[float, ...]) -> str:
        return "[" + ", ".join(num(x) for x in v) + "]"

    out = [f"# {line}".rstrip() for line in header.splitlines()]
    out += [f"name: {desc.name}", f"gravity: {vec(desc.gravity)}", "links:"]
    for lk in desc.links:
        ixx, iyy, izz, ixy, ixz, iyz = lk.inertia
        out += [f"  - name: {json.dumps(lk.name)}", f"    mass: {num(lk.mass)}",
                f"    com: {vec(lk.com)}",
                f"    inertia: {{ixx: {num(ixx)}, iyy: {num(iyy)}, izz: {num(izz)}, "
                f"ixy: {num(ixy)}, ixz: {num(ixz)}, iyz: {num(iyz)}}}"]
    out.append("joints:")
    for j in desc.joints:
        parent = WORLD if j.parent == WORLD else j.parent
        out += [f"  - name: {json.dumps(j.name)}", f"    type: {j.type}",
                f"    parent: {json.dumps(parent)}", f"    child: {json.dumps(j.child)}",
                f"    origin: {{xyz: {vec(j.xyz)}, rpy: {vec(j.rpy)}}}"]
        if j.type == "fixed":
            continue
        out += [f"    axis: {vec(j.axis)}",
                f"    friction: {{viscous: {num(j.viscous)}, coulomb: {num(j.coulomb)}}}",
                f"    armature: {num(j.armature)}"]
        limits = {k: getattr(j, k) for k in ("effort", "lower", "upper", "velocity")
                  if math.isfinite(getattr(j, k))}
        if limits:
            out.append("    limits: {" + ", ".join(f"{k}: {num(v)}" for k, v in limits.items())
                       + "}")
    c = desc.controller
    ts = c.settling_time
    shown = num(ts[0]) if len(set(ts)) == 1 else vec(ts)
    out += ["controller:", f"  settling_time: {shown}", f"  threshold: {num(c.threshold)}"]
    u = desc.uncertainty
    if u is not None:
        out.append("uncertainty:")
        if u.links:
            out.append("  links:")
            out += [f"    {json.dumps(lu.link)}: {{mass: {num(lu.relative)}}}" for lu in u.links]
        if u.joints:
            out.append("  joints:")
            out += [f"    {json.dumps(ju.joint)}: {{viscous: {num(ju.viscous)}, "
                    f"coulomb: {num(ju.coulomb)}}}" for ju in u.joints]
        if u.payload is not None:
            p = u.payload
            ixx, iyy, izz, ixy, ixz, iyz = p.inertia
            out.append(f"  payload: {{link: {json.dumps(p.link)}, mass: {num(p.mass)}, "
                       f"com: {vec(p.com)}, inertia: {{ixx: {num(ixx)}, iyy: {num(iyy)}, "
                       f"izz: {num(izz)}, ixy: {num(ixy)}, ixz: {num(ixz)}, iyz: {num(iyz)}}}}}")
        if u.boundary_layer is not None:
            out.append(f"  boundary_layer: {num(u.boundary_layer)}")
    return "\n".join(out) + "\n"


def parse_description(text: str, path: str = "<string>", *, strict: bool = False,
                      merge: Callable[[Node], list[Problem]] | None = None
                      ) -> RobotDescription:
    """Validate description ``text`` (links and joints, or a DH table: ``dh:``, see
    :mod:`ctcgen.description.dh`); ``path`` is used in messages only; ``merge``
    (see :func:`overlay_merger`) changes the node tree before it is validated, and its
    problems are reported with the description's."""
    reader = FieldReader(path)
    root = compose_document(text, path, reader, "write a robot description, see "
                                                "examples/pendulum.yaml")
    if is_dh(root):  # the dh: form: a DH table, converted to links and joints first
        tree, places = dh_nodes(reader, root)
        if merge is not None:
            reader.problems += merge(tree)
        return dh_description(reader, tree, places, path, strict)
    if merge is not None:
        reader.problems += merge(root)
    return describe_nodes(reader, root, path, strict)
