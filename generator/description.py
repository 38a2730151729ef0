"""The description stage's public names, kept importable from ``ctcgen.description``.

The stage is split by job; each name lives in one of these modules:

- :mod:`ctcgen.robot`: the data model (:class:`RobotDescription`, :class:`Link`,
  :class:`Joint`, :class:`Controller`, :func:`c_name`, :func:`internal_name`, WORLD);
- :mod:`ctcgen.nodes`: the hardened YAML node reader (:class:`Node`,
  :class:`FieldReader`, :func:`compose_document`, :func:`read_text`, the size guards);
- :mod:`ctcgen.validation`: every rule of a description, node tree -> description;
- :mod:`ctcgen.overlay`: overlays merged onto the node tree before validation;
- :mod:`ctcgen.yaml_format`: YAML text -> description (:func:`parse_description`) and
  back (:func:`to_yaml`); :mod:`ctcgen.urdf` the same for URDF.

ctcgen's own modules import from those homes, not from here.
"""
from __future__ import annotations

import os
from typing import Sequence

from .nodes import (MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES, FieldReader, Node, compose_document,
                    read_text)
from .overlay import OVERLAY_JOINT_KEYS, OVERLAY_KEYS, overlay_merger
from .robot import (JOINT_TYPES, WORLD, Controller, InertiaWarning, Joint, Link,
                    RobotDescription, c_name, internal_name)
from .validation import C_HEADERS, MAX_GAIN, PYTHON_MODULES, describe_nodes, robot_name_problem
from .yaml_format import parse_description, to_yaml


def load_description(path: str | os.PathLike[str], *, strict: bool = False,
                     mimic: str = "reject", overlay: str | os.PathLike[str] | None = None,
                     settling_time: float | Sequence[float] | None = None) -> RobotDescription:
    """Read and validate a robot description file.

    Parameters
    ----------
    path : path-like
        A YAML description (``.yaml``/``.yml``), or a URDF (``.urdf``).
    strict : bool
        Treat inertia that breaks the triangle inequalities as an error.
    mimic : {"reject", "independent"}
        URDF mimic joints: refuse them, or make each its own actuated joint.
    overlay : path-like, optional
        A YAML overlay (name, gravity, controller, per-joint armature, friction and
        limits) merged onto the description before it is validated; its problems are
        reported at their place in the overlay file.
    settling_time : float or sequence, optional
        Replaces the settling times (one value, or one per actuated joint), after the
        overlay; checked like the description's.

    Returns
    -------
    RobotDescription

    Raises
    ------
    DescriptionError
        Listing every problem found in the file, each with line and column.
    """
    merge = overlay_merger(overlay, settling_time)
    if os.fspath(path).lower().endswith(".urdf"):
        from .urdf import load_urdf

        if merge is None:
            return load_urdf(path, strict=strict, mimic=mimic)
        return load_urdf(path, strict=strict, mimic=mimic, merge=merge)
    text, shown = read_text(path)
    return parse_description(text, shown, strict=strict, merge=merge)


__all__ = ["load_description", "parse_description", "to_yaml", "describe_nodes",
           "overlay_merger", "robot_name_problem", "RobotDescription", "Link", "Joint",
           "Controller", "InertiaWarning", "c_name", "internal_name", "Node", "FieldReader",
           "compose_document", "read_text", "WORLD", "JOINT_TYPES", "MAX_FILE_BYTES",
           "MAX_NODES", "MAX_DEPTH", "MAX_GAIN", "C_HEADERS", "PYTHON_MODULES",
           "OVERLAY_KEYS", "OVERLAY_JOINT_KEYS"]
