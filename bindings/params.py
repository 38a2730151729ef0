"""A kernel's run-time parameters (``--params runtime`` builds): pi as a writable view of
the C ``NAME_params_t`` that every call passes first, its reset to the description's
values and rigid payloads added to a body's ten parameters.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ctcgen.description.validation import payload_problem

from .calls import KernelBase, KernelError


class RuntimeParams(KernelBase):
    """:attr:`params`, :meth:`params_default`, :meth:`add_payload` of a
    :class:`~ctcgen.bindings.kernel.Kernel`."""

    def _init_params(self) -> None:
        """Allocate the C struct of pi and set it to the description's values (builds
        with run-time parameters only)."""
        runtime = self.manifest.get("runtime_params")
        if runtime is not None:
            self._p_struct = self._ffi.new(f"{runtime['struct']} *")
            self._p_view = np.frombuffer(self._ffi.buffer(self._p_struct), dtype=self.dtype)
            self._pargs = (self._p_struct,)
            self.params_default()

    def _runtime(self, what: str) -> np.ndarray:
        if self._p_view is None:
            raise AttributeError(
                f"{what}: kernel {self.name!r} was built with --params literal (pi baked into "
                f"the C); rebuild it with `ctcgen build {self.manifest.get('source', 'ROBOT')} "
                f"--params runtime` to set the parameters at run time")
        return self._p_view

    @property
    def params(self) -> np.ndarray:
        """pi, (NP,): a numpy view of the C ``NAME_params_t`` that this kernel passes to
        every function (``--params runtime`` builds only; AttributeError otherwise).
        Writable in place (``k.params[3] = 0.1``, ``k.params[:] = pi``) or by assignment
        (``k.params = pi``, shape (NP,)); calls read it as it is then, :meth:`bind`'s
        included. Same order as :attr:`param_names`."""
        return self._runtime("params")

    @params.setter
    def params(self, pi: Any) -> None:
        view = self._runtime("params")
        a = np.asarray(pi)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"params: pi must be numeric, got dtype {a.dtype}")
        if a.shape != view.shape:
            raise ValueError(f"params: pi must have shape {view.shape} (NP = "
                             f"{view.shape[0]}: {', '.join(self.param_names[:2])}, ...), got "
                             f"{a.shape}")
        view[:] = a

    def params_default(self) -> np.ndarray:
        """Reset :attr:`params` to the description's pi (``NAME_params_default``);
        returns :attr:`params`."""
        view = self._runtime("params_default")
        rc = getattr(self._lib, f"{self.name}_params_default")(self._p_struct)
        if rc != 0:
            raise KernelError("params_default", rc)
        return view

    def add_payload(self, body: int | str, mass: float, com: Any = (0.0, 0.0, 0.0),
                    inertia: Any = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
        """Add a rigid payload to a body's ten parameters in :attr:`params`
        (``NAME_params_add_payload``): ``body`` its index (the joint that moves it,
        0..nq-1) or its link name; ``mass`` [kg] >= 0; ``com`` (3,) in the body frame [m];
        ``inertia`` (6,) about the payload's centre of mass, body axes, ixx iyy izz ixy
        ixz iyz [kg m^2]. Returns :attr:`params`.

        A payload that is not a rigid body is a ValueError with the description's
        message (``ctcgen.description.validation.payload_problem``: a value not finite, a negative
        mass, inertia without mass, inertia not positive semi-definite or breaking a
        triangle inequality); :attr:`params` is then unchanged."""
        view = self._runtime("add_payload")
        links = [b["link"] for b in self.manifest["runtime_params"]["bodies"]]
        if isinstance(body, str):
            if body not in links:
                raise ValueError(f"add_payload: no body {body!r}; one of {', '.join(links)}")
            body = links.index(body)
        if isinstance(body, bool) or not isinstance(body, (int, np.integer)) or \
                not 0 <= int(body) < self.nq:
            raise ValueError(f"add_payload: body must be an index 0..{self.nq - 1} or a link "
                             f"name, got {body!r}")
        c64 = np.asarray(com, dtype=float).reshape(-1)
        inertia64 = np.asarray(inertia, dtype=float).reshape(-1)
        if c64.shape != (3,) or inertia64.shape != (6,):
            raise ValueError(f"add_payload: com must have shape (3,) and inertia (6,), got "
                             f"{np.shape(com)} and {np.shape(inertia)}")
        problem = payload_problem(float(mass), c64, inertia64)
        if problem is not None:  # the description's rules, before the values are rounded
            raise ValueError(f"add_payload: {problem}")
        c = np.ascontiguousarray(c64, dtype=self.dtype)
        inertia_a = np.ascontiguousarray(inertia64, dtype=self.dtype)
        T = self._array_type
        rc = getattr(self._lib, f"{self.name}_params_add_payload")(
            self._p_struct, int(body), float(mass), self._ffi.from_buffer(T, c),
            self._ffi.from_buffer(T, inertia_a))
        if rc != 0:
            raise KernelError("add_payload", rc)
        return view
