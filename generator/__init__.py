"""ctcgen: robot description -> verified, malloc-free C kernels for computed-torque control.

    >>> import ctcgen
    >>> ctcgen.build("examples/pendulum.yaml")          # doctest: +SKIP
    >>> k = ctcgen.load("generated/pendulum")           # doctest: +SKIP
    >>> k.mass_matrix([0.3])                            # doctest: +SKIP

The public API is the names below, each imported from its stage's package on first use
(loading a description needs neither SymPy nor CasADi). The packages, one per stage, are
listed in docs/architecture.md; no public function shares its name with a module.
"""
from __future__ import annotations

import importlib.metadata
from typing import Any

#: The installed distribution's version: pyproject.toml is the one place it is written
#: (an editable install records it when installed: reinstall after changing it).
__version__: str = importlib.metadata.version("ctcgen")

#: Every public name: (the module that defines it, its name there).
_PUBLIC = {
    "build": ("ctcgen.pipeline.stages", "build"),
    "load": ("ctcgen.bindings.kernel", "load_kernel"),
    "load_description": ("ctcgen.description.loader", "load_description"),
    "derive": ("ctcgen.model.dynamics", "derive"),
    "gains": ("ctcgen.control.gains", "gains"),
    "verify": ("ctcgen.commands.verify", "verify"),
    "simulate": ("ctcgen.commands.simulate", "simulate"),
    "animate": ("ctcgen.commands.animate", "animate"),
    "load_scenario": ("ctcgen.commands.scenario", "load_scenario"),
    "base_parameters": ("ctcgen.model.recursive", "base_parameters"),
    "excite": ("ctcgen.commands.excite", "excite"),
    "identify": ("ctcgen.commands.identify", "identify"),
    "tune": ("ctcgen.commands.tune", "tune"),
}


def __getattr__(name: str) -> Any:
    """Import heavy stages (SymPy, CasADi) only when they are used (PEP 562)."""
    if name in _PUBLIC:
        import importlib

        module, attr = _PUBLIC[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ctcgen' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))


__all__ = ["__version__", "animate", "base_parameters", "build", "derive", "excite", "gains",
           "identify", "load", "load_description", "load_scenario", "simulate", "tune",
           "verify"]
