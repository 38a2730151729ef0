"""Kernel functions bound to fixed arrays for hot loops: :meth:`Binding.bind` returns a
:class:`Bound`, whose call is one cffi call on the arrays' current contents.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .calls import KernelBase, KernelError


class Bound:
    """One kernel function bound to fixed arrays by :meth:`Kernel.bind`.

    Calling it (no arguments) runs the C function on the current contents of the
    bound input arrays and writes ``out`` in place, with no conversion: the cost of
    one cffi call. Update the inputs in place (``q[:] = ...``) between calls.
    """

    __slots__ = ("_args", "_fn", "function", "inputs", "out")

    def __init__(self, function: str, inputs: dict[str, Any], out: Any, fn: Any,
                 args: tuple[Any, ...]):
        self.function, self.inputs, self.out = function, inputs, out
        self._fn, self._args = fn, args

    def __call__(self) -> Any:
        rc = self._fn(*self._args)
        if rc != 0:
            raise KernelError(self.function, rc)
        return self.out

    def __repr__(self) -> str:
        shapes = [o.shape for o in self.out] if isinstance(self.out, tuple) else self.out.shape
        return f"<ctcgen Bound {self.function}({', '.join(self.inputs)}) -> {shapes}>"

class Binding(KernelBase):
    """:meth:`bind` of a :class:`~ctcgen.bindings.kernel.Kernel`."""

    def bind(self, function: str, *args: Any,
             out: np.ndarray | tuple[np.ndarray, ...] | None = None) -> Bound:
        """Bind ``function`` (a method name, e.g. ``"computed_torque"``) to arrays, for
        hot loops: the returned :class:`Bound` call costs one cffi call.

        ``args`` are the method's arguments in its order. Arrays are used in place, so
        they must already be C-contiguous arrays of the kernel's dtype, all of shape
        (nq,) or all (N, nq) (one batched C call); the bound object keeps them alive.
        Gains are copied into their C struct now: bind again to change them. ``out``
        (allocated when not given; a tuple of arrays for a function with several outputs,
        e.g. the derivatives) must not overlap any input.
        """
        spec = self._specs.get(function)
        if spec is None:
            raise ValueError(f"bind: {function!r} is not a kernel function; one of "
                             f"{', '.join(self._specs)}")
        ins = [(a["name"], a["shape"]) for a in spec["args"] if a["direction"] == "in"
               and a["shape"] != "params"]
        shown = [shape if shape in ("gains", "robust") else n for n, shape in ins]
        if len(args) != len(ins):
            raise TypeError(f"bind: {function} takes {len(ins)} arguments "
                            f"({', '.join(shown)}), got {len(args)}")
        T = self._array_type
        c_args: list[Any] = list(self._pargs)  # the kernel's parameters, read at each call
        arrays: dict[str, np.ndarray] = {}
        for name, x in zip(shown, args):
            if name == "gains":
                c_args.append(self._gains_struct(x))
                continue
            if name == "robust":
                c_args.append(self._robust_struct(x))
                continue
            if not isinstance(x, np.ndarray) or x.dtype != self._np_dtype or \
                    not x.flags.c_contiguous:
                raise TypeError(f"bind: {name} must be a C-contiguous numpy array of dtype "
                                f"{self._np_dtype} (it is used in place); convert it once "
                                f"with np.ascontiguousarray({name}, dtype=np.{self._np_dtype})")
            if x.ndim not in (1, 2) or x.shape[-1] != self.nq:
                raise ValueError(f"bind: {name} must have shape ({self.nq},) or "
                                 f"(N, {self.nq}), got {x.shape}")
            arrays[name] = x
            c_args.append(self._ffi.from_buffer(T, x))
        lead = {x.shape[:-1] for x in arrays.values()}
        if len(lead) != 1:
            raise ValueError(f"bind: {function}: give all inputs as ({self.nq},) or all as "
                             f"(N, {self.nq}) with one N, got shapes "
                             f"{[x.shape for x in arrays.values()]}")
        shapes = [next(iter(lead)) + shape for shape in self._shapes[function]]
        single = len(shapes) == 1
        given = (None,) * len(shapes) if out is None else (out,) if single else out
        if not isinstance(given, (tuple, list)) or len(given) != len(shapes):
            raise ValueError(f"bind: {function} has {len(shapes)} outputs; out must be a "
                             f"tuple of {len(shapes)} arrays of shapes {shapes}")
        outs: list[np.ndarray] = []
        for o_given, shape in zip(given, shapes):
            o = np.empty(shape, dtype=self._np_dtype) if o_given is None else o_given
            if not isinstance(o, np.ndarray) or o.dtype != self._np_dtype or \
                    o.shape != shape or not o.flags.c_contiguous or not o.flags.writeable:
                raise ValueError(f"bind: out must be a writable C-contiguous {self._np_dtype} "
                                 f"array of shape {shape}" + ("" if single else
                                                              f" (one of {shapes})"))
            for name, x in [*arrays.items(), *(("another output", p) for p in outs)]:
                if np.may_share_memory(o, x):
                    raise ValueError(f"bind: out overlaps {name}; give it its own array")
            outs.append(o)
        c_args.extend(self._ffi.from_buffer(T, o, require_writable=True) for o in outs)
        result = outs[0] if single else tuple(outs)
        if lead == {()}:
            return Bound(function, arrays, result, self._single[function], tuple(c_args))
        return Bound(function, arrays, result, self._batch[function], (shapes[0][0], *c_args))
