"""Load a built kernel: NumPy in and out, methods named exactly like the C functions.

Each method takes one state (arrays of shape ``(nq,)``) or a batch (shape
``(N, nq)``, evaluated in one C call) and returns new arrays: vectors
``(nq,)`` / ``(N, nq)``, matrices ``(nq, nq)`` / ``(N, nq, nq)`` (row-major).
"""
from __future__ import annotations

import importlib.util
import inspect
import json
from pathlib import Path
from typing import Any

import numpy as np

from ctcgen.bindings.build import find_extension, module_name, read_stamp
from ctcgen.codegen.functions import (
    ERROR_MESSAGES,
    INTEGRATOR_IDS,
    LAW_IDS,
    TABLE,
    Arg,
    KernelFunction,
    structs_first,
)
from ctcgen.control.adaptive import Adaptive
from ctcgen.control.gains import Gains, Robust
from ctcgen.core.errors import CtcgenError
from ctcgen.description.validation import payload_problem
from ctcgen.model.parameters import Layout, base_from_manifest


class KernelError(ValueError):
    """A kernel returned a non-zero status code."""

    def __init__(self, function: str, code: int):
        self.function, self.code = function, code
        self.samples: tuple[np.ndarray, ...] | None = None
        super().__init__(f"{function}: {ERROR_MESSAGES.get(code, f'error code {code}')}")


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


class Kernel:
    """A compiled robot kernel; see the generated header for each function's equation."""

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
        runtime = manifest.get("runtime_params")
        #: Whether the functions read pi at run time (``--params runtime``): from the
        #: C struct behind :attr:`params`, passed to every call.
        self.runtime_params: bool = runtime is not None
        self._p_struct: Any = None
        self._p_view: np.ndarray | None = None
        self._pargs: tuple[Any, ...] = ()
        if runtime is not None:
            self._p_struct = self._ffi.new(f"{runtime['struct']} *")
            self._p_view = np.frombuffer(self._ffi.buffer(self._p_struct), dtype=self.dtype)
            self._pargs = (self._p_struct,)
            self.params_default()

    def __repr__(self) -> str:
        return (f"<ctcgen Kernel {self.name!r}: nq={self.nq}, {self.manifest['real']}, "
                f"{self.out_dir}>")

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as its folder (absolute) and the hash of the sources it was built from
        (and :attr:`params`, with run-time parameters); unpickling loads that folder
        again, e.g. in a process pool started with spawn."""
        params = None if self._p_view is None else self._p_view.tolist()
        return (_reload, (str(Path(self.out_dir).resolve()), self.manifest["sources_sha256"],
                          params))

    # ------------------------------------------------------------ run-time parameters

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

    # ------------------------------------------------------------------ plumbing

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

    # ------------------------------------------------------------------ the C API

    # The array functions of the C API (inverse_dynamics, mass_matrix, ...,
    # computed_torque) are methods made from ctcgen.codegen.functions.TABLE below the class.

    def gains_from_settling_time(self, t_s: Any) -> Gains:
        """kp = w0^2, kv = 2 w0 with w0 = P / t_s; ``t_s`` a scalar or shape (nq,)."""
        t = np.broadcast_to(np.asarray(t_s, dtype=self.dtype), (self.nq,))
        t = np.ascontiguousarray(t)
        g = self._ffi.new(f"{self.name}_gains_t *")
        rc = getattr(self._lib, f"{self.name}_gains_from_settling_time")(
            self._ffi.from_buffer(f"{self._ctype}[]", t), g)
        if rc != 0:
            raise KernelError("gains_from_settling_time", rc)
        return self._unpack(g)

    def default_gains(self) -> Gains:
        """Gains for the description's settling times."""
        g = self._ffi.new(f"{self.name}_gains_t *")
        rc = getattr(self._lib, f"{self.name}_default_gains")(g)
        if rc != 0:
            raise KernelError("default_gains", rc)
        return self._unpack(g)

    def simulate(self, gains: Gains | tuple[Any, Any], q0: Any, qd0: Any, q_ref: Any,
                 qd_ref: Any, qdd_ref: Any, disturbance: Any = None, *, dt: float,
                 control_every: int = 1, integrator: str = "rk4", saturate: bool = False,
                 plant: Kernel | None = None, t0: float = 0.0, law: str = "computed_torque",
                 robust: Robust | None = None) -> tuple[np.ndarray, ...]:
        """Closed loop in C (``NAME_simulate``): returns t (n+1,), q, qd, u (n+1, nq).

        The reference arrays have shape (n+1, nq), one sample per integrator step;
        ``disturbance`` (n, nq) or (n+1, nq) is added to u; ``plant`` is another
        kernel with the same joints whose forward dynamics (and, for ``implicit``,
        mass matrix and viscous friction) is integrated instead of this one's.
        ``integrator``: ``rk4``, ``semi_implicit_euler`` or ``implicit`` (Euler, implicit
        in the joint damping). ``law``: ``computed_torque`` or ``robust`` (with ``robust``,
        its constants; default :meth:`robust_default`). On a non-zero status the
        KernelError carries the arrays as ``samples`` (NaN after the failing step).
        """
        if law == "adaptive":
            raise ValueError("simulate: the adaptive law carries its estimates in a loop of its "
                             "own: call simulate_adaptive")
        return self._run_loop("simulate", lambda: [self._gains_struct(gains)], q0, qd0, q_ref,
                              qd_ref, qdd_ref, disturbance, dt=dt, control_every=control_every,
                              integrator=integrator, saturate=saturate, plant=plant, t0=t0,
                              law=law, robust=robust)

    def _run_loop(self, fname: str, settings: Any, q0: Any, qd0: Any, q_ref: Any,
                  qd_ref: Any, qdd_ref: Any, disturbance: Any, *, dt: float,
                  control_every: int, integrator: str, saturate: bool,
                  plant: Kernel | None, t0: float, pi_hat0: Any = None,
                  law: str = "computed_torque", robust: Robust | None = None
                  ) -> tuple[np.ndarray, ...]:
        """The C loop ``NAME_<fname>``: ``simulate`` (``settings()``: [gains struct]) or
        ``simulate_adaptive`` ([adaptive struct]; ``pi_hat0`` (nb,), and pi_hat
        (n+1, nb) returned last)."""
        refs = [self._array("simulate", k, v) for k, v in
                (("q_ref", q_ref), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref))]
        if refs[0].ndim != 2 or any(r.shape != refs[0].shape for r in refs):
            raise ValueError("simulate: q_ref, qd_ref and qdd_ref must have one shape (n+1, nq)")
        n = refs[0].shape[0] - 1
        x0, v0 = self._array("simulate", "q0", q0), self._array("simulate", "qd0", qd0)
        if x0.ndim != 1 or v0.ndim != 1:
            raise ValueError(f"simulate: q0 and qd0 must have shape ({self.nq},)")
        dist = self._ffi.NULL
        if disturbance is not None:
            d = self._array("simulate", "disturbance", disturbance)
            if d.ndim != 2 or d.shape[0] not in (n, n + 1):
                raise ValueError(f"simulate: disturbance must have shape ({n}, {self.nq})")
            dist = self._ffi.from_buffer(f"{self._ctype}[]", d)
        if integrator not in INTEGRATOR_IDS:
            raise ValueError(f"simulate: integrator must be one of {sorted(INTEGRATOR_IDS)}")
        if law not in LAW_IDS:
            raise ValueError(f"simulate: law must be one of {', '.join(LAW_IDS)}, got {law!r}")
        opt = self._ffi.new(f"{self.name}_sim_options_t *")
        opt.law = LAW_IDS[law]
        robust_struct = None
        if law == "robust":
            robust_struct = self._robust_struct(robust if robust is not None else
                                                self.robust_default())
            opt.robust = robust_struct
        opt.t0, opt.dt, opt.n_steps = t0, dt, n
        opt.control_every, opt.integrator, opt.saturate = control_every, \
            INTEGRATOR_IDS[integrator], int(bool(saturate))
        plant_viscous = None
        if plant is not None:
            if plant.nq != self.nq or plant.dtype != self.dtype:
                raise ValueError("simulate: the plant must have the same joints and precision")
            if plant.runtime_params:
                raise ValueError("simulate: the plant must be a --params literal build (its "
                                 "functions take no parameters); for this model with other "
                                 "parameters, build the plant's description literally")

            def address(function: str) -> int:
                fn = plant._ffi.addressof(plant._lib, f"{plant.name}_{function}")
                return int(plant._ffi.cast("uintptr_t", fn))

            opt.plant = self._ffi.cast(f"{self.name}_plant_fn", address("forward_dynamics"))
            opt.plant_mass_matrix = self._ffi.cast(f"{self.name}_mass_fn",
                                                   address("mass_matrix"))
            plant_viscous = np.array([j["viscous"] for j in plant.manifest["joints"]],
                                     dtype=self.dtype)
            opt.plant_viscous = self._ffi.from_buffer(f"{self._ctype}[]", plant_viscous)
        t = np.empty(n + 1, dtype=self.dtype)
        q, qd, u = (np.empty((n + 1, self.nq), dtype=self.dtype) for _ in range(3))
        extra_in: list[np.ndarray] = []
        extra_out: list[np.ndarray] = []
        if pi_hat0 is not None:
            nb = self._nb()
            p0 = np.ascontiguousarray(np.asarray(pi_hat0, dtype=self.dtype))
            if p0.shape != (nb,):
                raise ValueError(f"{fname}: pi_hat0 must have shape ({nb},), got {p0.shape}")
            extra_in.append(p0)
            extra_out.append(np.empty((n + 1, nb), dtype=self.dtype))

        def buf(a: np.ndarray) -> Any:
            return self._ffi.from_buffer(f"{self._ctype}[]", a)

        rc = getattr(self._lib, f"{self.name}_{fname}")(
            *self._pargs, opt, *settings(), buf(x0), buf(v0), *map(buf, extra_in),
            *map(buf, refs), dist, buf(t), buf(q), buf(qd), buf(u), *map(buf, extra_out))
        del plant_viscous, robust_struct  # read by the C loop through opt; alive until here
        if rc != 0:
            err = KernelError(fname, rc)
            err.samples = (t, q, qd, u, *extra_out)  # NaN after the failing step
            raise err
        return (t, q, qd, u, *extra_out)

    # ------------------------------------------------------------ the adaptive law

    def _nb(self) -> int:
        return self.sizes["nb"]

    def _adaptive_struct(self, adaptive: Adaptive) -> Any:
        """The ``NAME_adaptive_t`` of ``adaptive`` (its own, when a kernel made it)."""
        if not isinstance(adaptive, Adaptive):
            raise TypeError(f"adaptive must be an Adaptive (from default_adaptive() or "
                            f"adaptive_settings()), not {type(adaptive).__name__}")
        if adaptive.struct is not None and \
                self._ffi.typeof(adaptive.struct) is self._ffi.typeof(f"{self.name}_adaptive_t *"):
            return adaptive.struct
        nq, nb = self.nq, self._nb()
        parts = {k: np.asarray(getattr(adaptive, k), dtype=float).reshape(-1)
                 for k in ("lam", "kd", "gamma", "lower", "upper")}
        parts["leak"], parts["nominal"] = (np.reshape(x, -1) for x in adaptive.leak_terms())
        for k, x in parts.items():
            n = nq if k in ("lam", "kd") else nb
            if x.shape != (n,):
                raise ValueError(f"adaptive: {k} must have shape ({n},), got {x.shape}")
        a = self._ffi.new(f"{self.name}_adaptive_t *")
        for i in range(nq):
            getattr(a, "lambda")[i] = float(parts["lam"][i])
            a.kd[i] = float(parts["kd"][i])
        for i in range(nb):
            for k in ("gamma", "lower", "upper", "leak", "nominal"):
                getattr(a, k)[i] = float(parts[k][i])
        return a

    def _unpack_adaptive(self, a: Any) -> Adaptive:
        nq, nb = self.nq, self._nb()
        lam = getattr(a, "lambda")
        arrays = [np.array([lam[i] for i in range(nq)], dtype=self.dtype),
                  np.array([a.kd[i] for i in range(nq)], dtype=self.dtype),
                  *(np.array([getattr(a, k)[i] for i in range(nb)], dtype=self.dtype)
                    for k in ("gamma", "lower", "upper", "leak", "nominal"))]
        for x in arrays:
            x.setflags(write=False)  # the struct below must stay in step with them
        return Adaptive(*arrays, struct=a)

    def default_adaptive(self) -> Adaptive:
        """The adaptive law's settings for the description's settling times
        (``NAME_default_adaptive``)."""
        a = self._ffi.new(f"{self.name}_adaptive_t *")
        rc = getattr(self._lib, f"{self.name}_default_adaptive")(a)
        if rc != 0:
            raise KernelError("default_adaptive", rc)
        return self._unpack_adaptive(a)

    def adaptive_settings(self, t_s: Any = None, adaptation: float | None = None,
                          leakage: float | None = None) -> Adaptive:
        """Settings for settling times ``t_s`` [s] (scalar or (nq,); None: the
        description's), the rate factor ``adaptation`` and the leak factor ``leakage``
        (None: the defaults, :data:`ctcgen.control.adaptive.ADAPTATION` and
        :data:`~ctcgen.control.adaptive.LEAKAGE`), from the build's scaling (manifest
        "adaptive"; :func:`ctcgen.control.adaptive.settings`); the leak pulls towards the
        description's base parameters."""
        from ctcgen.control.adaptive import ADAPTATION, LEAKAGE, Scaling, settings

        ctl = self.manifest["controller"]
        a = settings(Scaling.from_manifest(self.manifest["adaptive"]),
                     ctl["settling_time"] if t_s is None else t_s, ctl["threshold"],
                     ADAPTATION if adaptation is None else adaptation,
                     nominal=np.array(self.manifest["parameters"]["base"]["default"]),
                     leakage=LEAKAGE if leakage is None else leakage)
        return self._unpack_adaptive(self._adaptive_struct(a))

    def adaptive_torque(self, adaptive: Adaptive, q: Any, qd: Any, q_ref: Any, qd_ref: Any,
                        qdd_ref: Any, pi_hat: Any) -> tuple[np.ndarray, np.ndarray]:
        """The Slotine-Li law (``NAME_adaptive_torque``): (u, pi_hat_dot), of shapes
        (nq,) and (nb,), or (N, nq) and (N, nb) for a batch (q, ... of shape (N, nq),
        pi_hat (N, nb))."""
        fname, nb = "adaptive_torque", self._nb()
        arrays = [self._array(fname, k, v) for k, v in
                  (("q", q), ("qd", qd), ("q_ref", q_ref), ("qd_ref", qd_ref),
                   ("qdd_ref", qdd_ref))]
        p = np.ascontiguousarray(np.asarray(pi_hat, dtype=self.dtype))
        if p.dtype.kind != "f" or p.ndim not in (1, 2) or p.shape[-1] != nb:
            raise ValueError(f"{fname}: pi_hat must have shape ({nb},) or (N, {nb}), got "
                             f"{p.shape}")
        shapes = {a.shape[:-1] for a in arrays} | {p.shape[:-1]}
        if len(shapes) != 1:
            raise ValueError(f"{fname}: give all inputs as single states or all as one batch "
                             f"of N, got shapes {[a.shape for a in arrays]} and {p.shape}")
        lead = shapes.pop()
        u = np.empty((*lead, self.nq), dtype=self.dtype)
        rate = np.empty((*lead, nb), dtype=self.dtype)
        T = f"{self._ctype}[]"
        args = [*self._pargs, self._adaptive_struct(adaptive),
                *(self._ffi.from_buffer(T, a) for a in (*arrays, p)),
                self._ffi.from_buffer(T, u, require_writable=True),
                self._ffi.from_buffer(T, rate, require_writable=True)]
        rc = self._single[fname](*args) if not lead else self._batch[fname](lead[0], *args)
        if rc != 0:
            raise KernelError(fname, rc)
        return u, rate

    def simulate_adaptive(self, adaptive: Adaptive, q0: Any, qd0: Any, pi_hat0: Any,
                          q_ref: Any, qd_ref: Any, qdd_ref: Any, disturbance: Any = None, *,
                          dt: float, control_every: int = 1, integrator: str = "rk4",
                          saturate: bool = False, plant: Kernel | None = None,
                          t0: float = 0.0) -> tuple[np.ndarray, ...]:
        """The adaptive law in the C loop (``NAME_simulate_adaptive``): returns t (n+1,),
        q, qd, u (n+1, nq) and pi_hat (n+1, nb). Arguments as :meth:`simulate`, with
        the settings ``adaptive`` and the initial estimates ``pi_hat0`` (nb,)."""
        return self._run_loop("simulate_adaptive", lambda: [self._adaptive_struct(adaptive)],
                              q0, qd0, q_ref, qd_ref, qdd_ref, disturbance, dt=dt,
                              control_every=control_every, integrator=integrator,
                              saturate=saturate, plant=plant, t0=t0, pi_hat0=pi_hat0)

    def _unpack(self, g: Any) -> Gains:
        kp = np.array([g.kp[i] for i in range(self.nq)], dtype=self.dtype)
        kv = np.array([g.kv[i] for i in range(self.nq)], dtype=self.dtype)
        kp.setflags(write=False)  # the struct below must stay in step with them
        kv.setflags(write=False)
        return Gains(kp=kp, kv=kv, struct=g)


def _array_method(spec: KernelFunction) -> Any:
    """The :class:`Kernel` method of an array function of the table: NumPy arrays in,
    one new array out; one state through the no-copy fast path, anything else (other
    dtypes, lists, batches) through :meth:`Kernel._call`."""
    fname, outputs = spec.name, spec.outputs
    single = len(outputs) == 1
    structs = [a.shape for a in structs_first(spec)]  # gains, robust constants: first
    n_structs = len(structs)
    names = [a.python_name for a in spec.inputs[n_structs:]]
    arity = len(spec.inputs)
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)] + [
        inspect.Parameter(a.python_name, inspect.Parameter.POSITIONAL_OR_KEYWORD)
        for a in spec.inputs]
    signature = inspect.Signature(params, return_annotation=np.ndarray if single else tuple)

    def result(outs: list[np.ndarray]) -> Any:
        return outs[0] if single else tuple(outs)

    def method(self: Kernel, *args: Any, **kwargs: Any) -> Any:
        if kwargs or len(args) != arity:
            args = signature.bind(self, *args, **kwargs).args[1:]
        shapes = self._shapes[fname]
        named = dict(zip([o.name for o in outputs], shapes))
        if not n_structs:
            found = self._fast(fname, args, shapes)
            return result(found if found is not None else
                          self._call(fname, dict(zip(names, args)), named))
        c_structs = tuple(self._struct(shape, x) for shape, x in zip(structs, args[:n_structs]))
        arrays = args[n_structs:]
        found = self._fast(fname, arrays, shapes, structs=c_structs)
        if found is not None:
            return result(found)
        return result(self._call(fname, dict(zip(names, arrays)), named, structs=c_structs))

    def shape_text(out: Arg) -> str:
        dims = ", ".join(out.dims)
        return f"{out.name} of shape ({dims}{',' if len(out.dims) == 1 else ''})"

    what = shape_text(outputs[0]) if single else \
        "a tuple (" + ", ".join(shape_text(o) for o in outputs) + ")"
    doc = [spec.summary, *spec.details, "",
           f"Inputs of shape (nq,), or all (N, nq) for a batch; returns {what}, each with a "
           f"leading N for a batch. Same as the C function NAME_{fname}."]
    method.__name__ = method.__qualname__ = fname
    method.__qualname__ = f"Kernel.{fname}"
    method.__doc__ = "\n".join(doc)
    method.__signature__ = signature  # type: ignore[attr-defined]
    return method


for _spec in TABLE:
    if _spec.python == "array":
        setattr(Kernel, _spec.name, _array_method(_spec))
    elif not callable(getattr(Kernel, _spec.name, None)):
        raise RuntimeError(f"Kernel has no method for {_spec.name} (python='custom')")
del _spec


def _reload(out_dir: str, sources_sha256: str, params: list[float] | None = None) -> Kernel:
    """Unpickle a :class:`Kernel`: load its folder, which must still hold that build
    (and set its run-time parameters, if it had them)."""
    kernel = load_kernel(out_dir)
    if kernel.manifest["sources_sha256"] != sources_sha256:
        raise RuntimeError(f"{out_dir}: rebuilt since this kernel was pickled (sources "
                           f"{sources_sha256[:12]}, now {kernel.manifest['sources_sha256'][:12]}); "
                           f"load it again with ctcgen.load({out_dir!r})")
    if params is not None:
        kernel.params = params
    return kernel


#: The manifest layout this version of ctcgen reads (``schema`` in manifest.json).
MANIFEST_SCHEMA = 1


class StaleBuildError(CtcgenError, RuntimeError):
    """The folder holds a build that this version of ctcgen cannot load."""

    exit_code = 2


def _rebuild_hint(out_dir: Path, manifest: dict[str, Any]) -> str:
    paths = (read_stamp(out_dir) or {}).get("paths")  # this machine's path, if it built it
    source = paths.get("source") if isinstance(paths, dict) else None
    if not isinstance(source, str):
        source = manifest.get("source") if isinstance(manifest.get("source"), str) else None
    return f"rebuild with `ctcgen build {source or 'ROBOT.yaml'} -o {out_dir} --force`"


def load_kernel(out_dir: str | Path) -> Kernel:
    """Load the kernel built in ``out_dir`` (a folder written by ``ctcgen build``).

    Raises
    ------
    FileNotFoundError
        If the folder has no manifest or no compiled extension (build it first).
    StaleBuildError
        If the folder was built by another version of ctcgen, or its manifest or
        extension cannot be read (the message says how to rebuild it).
    """
    from ctcgen import __version__

    out_dir = Path(out_dir)
    try:
        manifest = json.loads((out_dir / "manifest.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{out_dir}: no manifest.json; run `ctcgen build` first") from None
    except (OSError, ValueError) as exc:
        raise StaleBuildError(f"{out_dir}/manifest.json cannot be read ({exc}); "
                              f"{_rebuild_hint(out_dir, {})}") from None
    if not isinstance(manifest, dict):
        raise StaleBuildError(f"{out_dir}/manifest.json is not a ctcgen manifest; "
                              f"{_rebuild_hint(out_dir, {})}")
    built_by = (manifest.get("versions") or {}).get("ctcgen") \
        if isinstance(manifest.get("versions"), dict) else None
    if manifest.get("schema") != MANIFEST_SCHEMA or built_by != __version__:
        raise StaleBuildError(
            f"{out_dir}: built by ctcgen {built_by or '(unknown version)'} (manifest schema "
            f"{manifest.get('schema')}), which ctcgen {__version__} cannot load; "
            f"{_rebuild_hint(out_dir, manifest)}")
    path = find_extension(out_dir, manifest)
    if path is None:
        raise FileNotFoundError(
            f"{out_dir}: no compiled extension {module_name(manifest)}*; run `ctcgen build "
            f"{manifest.get('source', 'ROBOT.yaml')} -o {out_dir}` to compile it")
    spec = importlib.util.spec_from_file_location(module_name(manifest), path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
        return Kernel(out_dir, manifest, module)
    except (ImportError, AttributeError, KeyError, TypeError) as exc:  # damaged or mismatched
        raise StaleBuildError(f"{path}: cannot be loaded ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''}); "
                              f"{_rebuild_hint(out_dir, manifest)}") from None
