"""The description stage: readers (YAML, URDF), overlays and validation -> one frozen
:class:`RobotDescription`; its public names are importable from here.

The stage is split by job; each name lives in one of these modules:

- :mod:`ctcgen.description.robot`: the data model (:class:`RobotDescription`, :class:`Link`,
  :class:`Joint`, :class:`Controller`, :func:`c_name`, :func:`internal_name`, WORLD);
- :mod:`ctcgen.description.nodes`: the hardened YAML node reader (:class:`Node`,
  :class:`FieldReader`, :func:`compose_document`, :func:`read_text`, the size guards);
- :mod:`ctcgen.description.validation`: every rule of a description, node tree -> description;
- :mod:`ctcgen.description.overlay`: overlays merged onto the node tree before validation;
- :mod:`ctcgen.description.yaml_format`: YAML text -> description (:func:`parse_description`) and
  back (:func:`to_yaml`); :mod:`ctcgen.description.urdf` the same for URDF;
- :mod:`ctcgen.description.mjcf`: MJCF compiled by MuJoCo -> description (:func:`mjcf_description`);
- :mod:`ctcgen.description.dh`: the YAML description's ``dh:`` form, a DH table -> links and
  joints (standard and modified conventions);
- :mod:`ctcgen.description.formats`: the format told by content (:func:`detect`), its reader;
- :mod:`ctcgen.description.xacro_format`: xacro expanded (the PyPI xacro) for the URDF reader;
- :mod:`ctcgen.description.loader`: :func:`load_description`, the one entry point (files and stdin).

ctcgen's own modules import from those homes, not from here.
"""
from __future__ import annotations

import importlib
from typing import Any

#: Where each public name of the description stage lives (imported on first use).
HOMES: dict[str, tuple[str, ...]] = {
    "robot": ("JOINT_TYPES", "WORLD", "Controller", "IgnoredWarning", "InertiaWarning",
              "Joint", "Link", "RobotDescription", "Snapped", "c_name", "internal_name"),
    "nodes": ("MAX_DEPTH", "MAX_FILE_BYTES", "MAX_NODES", "FieldReader", "Node",
              "compose_document", "read_text"),
    "validation": ("C_HEADERS", "MAX_GAIN", "PYTHON_MODULES", "check_inertia",
                   "describe_nodes", "payload_problem", "robot_name_problem"),
    "overlay": ("OVERLAY_JOINT_KEYS", "OVERLAY_KEYS", "overlay_merger"),
    "yaml_format": ("parse_description", "to_yaml"),
    "formats": ("FORMATS", "detect"),
    "xacro_format": ("expand", "find_package", "read_xacro"),
    "loader": ("load_description",),
}
_HOME = {name: module for module, names in HOMES.items() for name in names}


def __getattr__(name: str) -> Any:
    """``ctcgen.description.X``: X from its home module (PEP 562)."""
    if name not in _HOME:
        raise AttributeError(f"module 'ctcgen.description' has no attribute {name!r}")
    return getattr(importlib.import_module(f"ctcgen.description.{_HOME[name]}"), name)


def __dir__() -> list[str]:
    return sorted([*_HOME, "HOMES"])
