"""Loading a description: the file (or standard input, ``-``) read, its format told by
its content (:mod:`ctcgen.description.formats`), the overlay merged, the settling time set.

This sits above the readers (:mod:`ctcgen.description.yaml_format`,
:mod:`ctcgen.description.urdf`, ...), which do
not import each other or this module. Loading imports neither SymPy nor CasADi.
"""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from .formats import ReadOptions, read_description, read_source
from .overlay import overlay_merger
from .robot import RobotDescription


def load_description(path: str | os.PathLike[str], *, strict: bool = False,
                     mimic: str = "reject", overlay: str | os.PathLike[str] | None = None,
                     settling_time: float | Sequence[float] | None = None,
                     name: str | None = None,
                     extra: Mapping[str, Any] | None = None) -> RobotDescription:
    """Read and validate a robot description file.

    Parameters
    ----------
    path : path-like
        A description in any format :mod:`ctcgen.description.formats` reads (a YAML
        description, a URDF, ...), told by its content, not its suffix; ``-`` reads
        standard input.
    strict : bool
        Treat inertia that breaks the triangle inequalities as an error.
    mimic : {"reject", "independent"}
        URDF mimic joints: refuse them, or make each its own actuated joint.
    overlay : path-like, optional
        A YAML overlay (name, gravity, controller, per-joint armature, friction and
        limits, payloads) merged onto the description before it is validated; its
        problems are reported at their place in the overlay file.
    settling_time : float or sequence, optional
        Replaces the settling times (one value, or one per actuated joint), after the
        overlay; checked like the description's.
    name : str, optional
        Replaces the robot name the file gives (URDF).
    extra : mapping, optional
        Options of one format, by that format's keys.

    Returns
    -------
    RobotDescription

    Raises
    ------
    DescriptionError
        Listing every problem found in the file, each with line and column.
    """
    merge = overlay_merger(overlay, settling_time)
    text, shown = read_source(os.fspath(path))
    return read_description(text, shown, ReadOptions(strict=strict, mimic=mimic, merge=merge,
                                                     name=name, extra=extra or {}))
