"""Which reader reads a description file: a URDF by its suffix (``.urdf``), YAML otherwise.

This sits above both readers (:mod:`ctcgen.description.yaml_format`,
:mod:`ctcgen.description.urdf`), which do
not import each other or this module. Loading imports neither SymPy nor CasADi.
"""
from __future__ import annotations

import os
from collections.abc import Sequence

from .nodes import read_text
from .overlay import overlay_merger
from .robot import RobotDescription
from .urdf import load_urdf
from .yaml_format import parse_description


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
        limits, payloads) merged onto the description before it is validated; its
        problems are reported at their place in the overlay file.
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
        if merge is None:
            return load_urdf(path, strict=strict, mimic=mimic)
        return load_urdf(path, strict=strict, mimic=mimic, merge=merge)
    text, shown = read_text(path)
    return parse_description(text, shown, strict=strict, merge=merge)
