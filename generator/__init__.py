"""ctcgen: robot description -> verified, malloc-free C kernels for computed-torque control.

    >>> import ctcgen
    >>> ctcgen.build("examples/pendulum.yaml")          # doctest: +SKIP
    >>> k = ctcgen.load("generated/pendulum")           # doctest: +SKIP
    >>> k.mass_matrix([0.3])                            # doctest: +SKIP
"""
from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "build": ("ctcgen.pipeline", "build"),
    "load": ("ctcgen.bindings.kernel", "load_kernel"),
    "load_description": ("ctcgen.description", "load_description"),
    "derive": ("ctcgen.dynamics", "derive"),
    "gains": ("ctcgen.control", "gains"),
    "verify": ("ctcgen.verify", "verify"),
    "simulate": ("ctcgen.simulate", "simulate"),
    "load_scenario": ("ctcgen.scenario", "load_scenario"),
}


def __getattr__(name: str) -> Any:
    """Import heavy stages (SymPy, CasADi) only when they are used."""
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'ctcgen' has no attribute {name!r}")


__all__ = list(_LAZY) + ["__version__"]
