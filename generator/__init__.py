"""ctcgen: robot description -> verified, malloc-free C kernels for computed-torque control.

    >>> import ctcgen
    >>> ctcgen.build("examples/pendulum.yaml")          # doctest: +SKIP
    >>> k = ctcgen.load("generated/pendulum")           # doctest: +SKIP
    >>> k.mass_matrix([0.3])                            # doctest: +SKIP

``ctcgen.verify``, ``ctcgen.simulate``, ``ctcgen.animate``, ``ctcgen.excite`` and
``ctcgen.identify`` are each both a function and a submodule of that name. Importing a
submodule binds it on the package
(``import ctcgen.verify`` does, and so does any import of ``ctcgen.verify.something``), so a
plain lazily imported function would be replaced by the module after the first import.
Instead the name is always the submodule, made callable: ``ctcgen.verify(...)`` calls
``ctcgen.verify.verify(...)``, before and after any import, while ``import ctcgen.verify
as m`` and ``from ctcgen.verify import relative_error`` keep their usual meaning.
"""
from __future__ import annotations

import sys
import types
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "build": ("ctcgen.pipeline", "build"),
    "load": ("ctcgen.bindings.kernel", "load_kernel"),
    "load_description": ("ctcgen.loader", "load_description"),
    "derive": ("ctcgen.dynamics", "derive"),
    "gains": ("ctcgen.control", "gains"),
    "verify": ("ctcgen.verify", "verify"),
    "simulate": ("ctcgen.simulate", "simulate"),
    "animate": ("ctcgen.animate", "animate"),
    "load_scenario": ("ctcgen.scenario", "load_scenario"),
    "base_parameters": ("ctcgen.parameters", "base_parameters"),
    "excite": ("ctcgen.excite", "excite"),
    "identify": ("ctcgen.identify", "identify"),
    "tune": ("ctcgen.tune", "tune"),
}
#: Public functions that share their name with the submodule defining them.
_CALLABLE_SUBMODULES = {name for name, (module, attr) in _LAZY.items()
                        if module == f"{__name__}.{name}" and attr == name}


class _CallableModule(types.ModuleType):
    """A submodule that is also its namesake function: calling it calls ``module.NAME``
    (looked up at each call, so patching the function works as usual)."""

    def _function(self) -> Any:
        return self.__dict__[self.__name__.rpartition(".")[2]]

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._function()(*args, **kwargs)

    @property
    def __wrapped__(self) -> Any:  # inspect.signature() and help() follow it
        return self._function()

    def __repr__(self) -> str:
        name = self.__name__
        return f"<function {name} (and module {name!r}): call {name}(...)>"


class _Package(types.ModuleType):
    """The ``ctcgen`` package: binding a submodule onto it cannot shadow a public function."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _CALLABLE_SUBMODULES and isinstance(value, types.ModuleType) and \
                type(value) is types.ModuleType:
            value.__class__ = _CallableModule
        super().__setattr__(name, value)


def __getattr__(name: str) -> Any:
    """Import heavy stages (SymPy, CasADi) only when they are used."""
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        loaded = importlib.import_module(module)
        if name in _CALLABLE_SUBMODULES:
            return loaded  # bound on the package by the import, made callable above
        return getattr(loaded, attr)
    raise AttributeError(f"module 'ctcgen' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


sys.modules[__name__].__class__ = _Package

__all__ = list(_LAZY)
__all__ += ["__version__"]
