"""What every call of a kernel goes through: its arrays checked and converted (a no-copy
path for one state, the general path for lists and batches), the C structs of the gains
and the robust constants, and :class:`KernelError`, a non-zero status of a C function.
:class:`KernelBase` holds a loaded extension's state; :class:`ctcgen.bindings.kernel.Kernel`
adds the run-time parameters, :meth:`~Kernel.bind` and the C loops to it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ctcgen.codegen.functions import ERROR_MESSAGES
from ctcgen.control.gains import Gains, Robust
from ctcgen.model.parameters import Layout, base_from_manifest


class KernelError(ValueError):
    """A kernel returned a non-zero status code."""

    def __init__(self, function: str, code: int):
        self.function, self.code = function, code
        self.samples: tuple[np.ndarray, ...] | None = None
        super().__init__(f"{function}: {ERROR_MESSAGES.get(code, f'error code {code}')}")

class KernelBase:
    """A loaded extension's functions and sizes, and the calls' plumbing."""

    def __init__(self, out_dir: Path, manifest: dict[str, Any], module: Any):
        self.out_dir = out_dir
        self.manifest = manifest
        self.name: str = manifest["name"]
        self.nq: int = manifest["nq"]
        self.joint_names: tuple[str, ...] = tuple(j["name"] for j in manifest["joints"])
        self.dtype = np.float32 if manifest["real"] == "float" else np.float64
        self._ffi, self._lib = module.ffi, module.lib
        self._ctype = manifest["real"]
        self._array_type = self._ffi.typeof(f"{self._ctype}[]")
        self._np_dtype = np.dtype(self.dtype)
        self._vec = (self.nq,)
        #: The sizes of the kernel's arrays (NAME_NQ, ...), by name.
        self.sizes: dict[str, int] = {z["name"]: z["value"] for z in manifest["sizes"]}
        #: Per array function, the shape of each of its outputs (one state).
        self._shapes: dict[str, tuple[tuple[int, ...], ...]] = {
            f["name"]: tuple(tuple(self.sizes[d] for d in a["dims"]) for a in f["args"]
                             if a["direction"] == "out")
            for f in manifest["functions"]
            if all(a["dims"] for a in f["args"] if a["direction"] == "out")}
        self._gains_ptr = self._ffi.typeof(f"{self.name}_gains_t *")
        self._single = {f["name"]: getattr(self._lib, f"{self.name}_{f['name']}")
                        for f in manifest["functions"]}
        self._batch = {f["name"]: getattr(self._lib, f"{self.name}_batch_{f['name']}")
                       for f in manifest["functions"] if f["batch"]}
        self._specs = {f["name"]: f for f in manifest["functions"] if f["batch"]}
        self._last_gains: tuple[Any, Any] = (None, None)
        params = manifest.get("parameters")
        #: The names of the dynamic parameters pi, the columns of ``regressor`` (length
        #: ``sizes["np"]``), and the description's values of them.
        self.param_names: tuple[str, ...] = tuple(params["names"]) if params else ()
        self.default_params: np.ndarray = np.array(params["default"] if params else [])
        #: The base parameters (columns of ``base_regressor``), as the build computed them.
        self.base_parameters = base_from_manifest(params) if params else None
        #: pi's layout (10 per body, then viscous, Coulomb, armature per joint), as the
        #: manifest's "parameters" / "layout" records it.
        self.layout: Layout | None = Layout.from_manifest(params) if params else None
        #: Whether the functions read pi at run time (``--params runtime``); the C struct
        #: of pi and the arguments every call passes first (set by RuntimeParams).
        self.runtime_params: bool = manifest.get("runtime_params") is not None
        self._p_struct: Any = None
        self._p_view: np.ndarray | None = None
        self._pargs: tuple[Any, ...] = ()

    def _array(self, fname: str, argname: str, x: Any) -> np.ndarray:
        a = np.asarray(x)
        if a.dtype.kind not in "fiu":
            raise TypeError(f"{fname}: {argname} must be numeric, got dtype {a.dtype}")
        a = np.ascontiguousarray(a, dtype=self.dtype)
        if a.ndim not in (1, 2) or a.shape[-1] != self.nq:
            raise ValueError(f"{fname}: {argname} must have shape ({self.nq},) or (N, {self.nq}), "
                             f"got {a.shape}")
        return a

    def _fast(self, fname: str, inputs: tuple[Any, ...], shapes: tuple[tuple[int, ...], ...],
              structs: tuple[Any, ...] = ()) -> list[np.ndarray] | None:
        """One state given as contiguous arrays of the kernel's dtype: no copies. None
        means "take the general path" (other types, shapes, batches)."""
        fb, T, dt, vec = self._ffi.from_buffer, self._array_type, self._np_dtype, self._vec
        try:  # from_buffer refuses non-contiguous arrays, getattr fails on non-arrays
            bufs = [fb(T, a) for a in inputs if a.dtype is dt and a.shape == vec]
        except (AttributeError, TypeError, ValueError, BufferError):
            return None
        if len(bufs) != len(inputs):
            return None
        outs = [np.empty(shape, dtype=dt) for shape in shapes]
        bufs.extend(fb(T, out) for out in outs)
        rc = self._single[fname](*self._pargs, *structs, *bufs)
        if rc != 0:
            raise KernelError(fname, rc)
        return outs

    def _call(self, fname: str, inputs: dict[str, Any], outputs: dict[str, tuple[int, ...]],
              structs: tuple[Any, ...] = ()) -> list[np.ndarray]:
        """The general path: any array-likes, single states or batches. ``structs``: the
        C structs passed first (the gains, the robust constants), shared by a batch."""
        arrays = [self._array(fname, k, v) for k, v in inputs.items()]
        batched = {a.ndim == 2 for a in arrays}
        if len(batched) > 1:
            raise ValueError(f"{fname}: mix of single states and batches; give all inputs as "
                             f"(nq,) or all as (N, nq)")
        n = arrays[0].shape[0] if arrays[0].ndim == 2 else None
        if n is not None and any(a.shape[0] != n for a in arrays):
            raise ValueError(f"{fname}: batch sizes differ: {[a.shape[0] for a in arrays]}")
        lead = () if n is None else (n,)
        outs = [np.empty(lead + shape, dtype=self.dtype) for shape in outputs.values()]
        ptr = f"{self._ctype}[]"
        args = [self._ffi.from_buffer(ptr, a) for a in arrays]
        args += [self._ffi.from_buffer(ptr, o, require_writable=True) for o in outs]
        args[:0] = [*self._pargs, *structs]
        rc = self._single[fname](*args) if n is None else self._batch[fname](n, *args)
        if rc != 0:
            raise KernelError(fname, rc)
        return outs

    def _gains_struct(self, gains: Gains | tuple[Any, Any]) -> Any:
        if isinstance(gains, Gains) and gains.struct is not None and \
                self._ffi.typeof(gains.struct) is self._gains_ptr:
            return gains.struct
        if isinstance(gains, Gains):
            kp, kv = gains.kp, gains.kv
        elif isinstance(gains, (tuple, list)) and len(gains) == 2:
            kp, kv = gains
        else:
            raise TypeError(f"gains must be a Gains (from default_gains() or "
                            f"gains_from_settling_time()) or a pair (kp, kv), not "
                            f"{type(gains).__name__}")
        kp = np.asarray(kp, dtype=float).reshape(-1)
        kv = np.asarray(kv, dtype=float).reshape(-1)
        if kp.shape != (self.nq,) or kv.shape != (self.nq,):
            raise ValueError(f"gains: kp and kv must have shape ({self.nq},)")
        g = self._ffi.new(f"{self.name}_gains_t *")
        for i in range(self.nq):
            g.kp[i], g.kv[i] = float(kp[i]), float(kv[i])
        return g

    def _robust_struct(self, robust: Robust) -> Any:
        """The C struct of the robust law's constants (a kernel's Robust carries its own)."""
        if isinstance(robust, Robust) and robust.struct is not None and \
                self._ffi.typeof(robust.struct) is self._ffi.typeof(f"{self.name}_robust_t *"):
            return robust.struct
        if not isinstance(robust, Robust):
            raise TypeError(f"robust must be a Robust (from robust_default() or "
                            f"ctcgen.control.gains.Robust(alpha, phi0, phi1, phi2, epsilon)), not "
                            f"{type(robust).__name__}")
        r = self._ffi.new(f"{self.name}_robust_t *")
        for f in Robust.FIELDS:
            setattr(r, f, float(getattr(robust, f)))
        return r

    def _struct(self, shape: str, x: Any) -> Any:
        """The C struct of a leading struct argument: gains (cached: the last kernel
        Gains given) or robust constants."""
        if shape != "gains":
            return self._robust_struct(x)
        if x is not self._last_gains[0] and isinstance(x, Gains) and x.struct is not None:
            self._last_gains = (x, self._gains_struct(x))  # checked once, then reused
        return self._last_gains[1] if x is self._last_gains[0] and x is not None else \
            self._gains_struct(x)

    def robust_default(self) -> Robust:
        """This build's robust constants (``NAME_robust_default``,
        ``NAME_ROBUST_DEFAULT``): sampled from the description's uncertainty."""
        r = self._ffi.new(f"{self.name}_robust_t *")
        rc = getattr(self._lib, f"{self.name}_robust_default")(r)
        if rc != 0:
            raise KernelError("robust_default", rc)
        return Robust(*(float(getattr(r, f)) for f in Robust.FIELDS), struct=r)
