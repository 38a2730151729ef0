"""The description stage's public names, kept importable from ``ctcgen.description``.

The stage is split by job; each name lives in one of these modules:

- :mod:`ctcgen.robot`: the data model (:class:`RobotDescription`, :class:`Link`,
  :class:`Joint`, :class:`Controller`, :func:`c_name`, :func:`internal_name`, WORLD);
- :mod:`ctcgen.nodes`: the hardened YAML node reader (:class:`Node`,
  :class:`FieldReader`, :func:`compose_document`, :func:`read_text`, the size guards);
- :mod:`ctcgen.validation`: every rule of a description, node tree -> description;
- :mod:`ctcgen.overlay`: overlays merged onto the node tree before validation;
- :mod:`ctcgen.yaml_format`: YAML text -> description (:func:`parse_description`) and
  back (:func:`to_yaml`); :mod:`ctcgen.urdf` the same for URDF;
- :mod:`ctcgen.loader`: :func:`load_description`, which picks the reader by suffix.

ctcgen's own modules import from those homes, not from here.
"""
from __future__ import annotations

from .loader import load_description
from .nodes import (
                    MAX_DEPTH,
                    MAX_FILE_BYTES,
                    MAX_NODES,
                    FieldReader,
                    Node,
                    compose_document,
                    read_text,
)
from .overlay import OVERLAY_JOINT_KEYS, OVERLAY_KEYS, overlay_merger
from .robot import (
                    JOINT_TYPES,
                    WORLD,
                    Controller,
                    InertiaWarning,
                    Joint,
                    Link,
                    RobotDescription,
                    c_name,
                    internal_name,
)
from .validation import C_HEADERS, MAX_GAIN, PYTHON_MODULES, describe_nodes, robot_name_problem
from .yaml_format import parse_description, to_yaml

__all__ = [
                    "C_HEADERS",
                    "JOINT_TYPES",
                    "MAX_DEPTH",
                    "MAX_FILE_BYTES",
                    "MAX_GAIN",
                    "MAX_NODES",
                    "OVERLAY_JOINT_KEYS",
                    "OVERLAY_KEYS",
                    "PYTHON_MODULES",
                    "WORLD",
                    "Controller",
                    "FieldReader",
                    "InertiaWarning",
                    "Joint",
                    "Link",
                    "Node",
                    "RobotDescription",
                    "c_name",
                    "compose_document",
                    "describe_nodes",
                    "internal_name",
                    "load_description",
                    "overlay_merger",
                    "parse_description",
                    "read_text",
                    "robot_name_problem",
                    "to_yaml",
]
