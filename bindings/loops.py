"""The C loops of a kernel: the closed loop ``NAME_simulate`` (computed torque, robust)
and the adaptive laws' ``NAME_simulate_adaptive`` and ``NAME_simulate_composite`` with
their estimates, and the adaptive law's settings and torque.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ctcgen.codegen.functions import INTEGRATOR_IDS, LAW_IDS
from ctcgen.control.adaptive import Adaptive
from ctcgen.control.gains import Gains, Robust

from .calls import KernelBase, KernelError

if TYPE_CHECKING:
    from .kernel import Kernel


class Loops(KernelBase):
    """:meth:`simulate`, :meth:`simulate_adaptive` and the adaptive law of a
    :class:`~ctcgen.bindings.kernel.Kernel`."""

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
        in the joint damping). ``law``: the name of a law of ``ctcgen.control.laws.LAWS`` without
        extra state (all but ``adaptive``, which :meth:`simulate_adaptive` runs); with
        ``robust``, its constants (default :meth:`robust_default`). On a non-zero status the
        KernelError carries the arrays as ``samples`` (NaN after the failing step).
        """
        from ctcgen.control.laws import BY_NAME

        if law in BY_NAME and BY_NAME[law].state:
            raise ValueError(f"simulate: the {law} law carries its estimates in a loop of its "
                             f"own: call simulate_{law}")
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

    def composite_update(self, adaptive: Adaptive, c: Any, q: Any, qd: Any, q_ref: Any,
                         qd_ref: Any, qdd_ref: Any, u: Any, pi_hat: Any, P: Any, Fp: Any,
                         Fr: Any, Fu: Any, Yr: Any) -> tuple[np.ndarray, ...]:
        """One update of the composite law's estimator (``NAME_composite_update``):
        returns pi_hat (nb,), P (nb, nb), F[Y_p], F[Y_r] (nq, nb), F[u] (nq,), Y_r (nq, nb)
        after it and e_p (nq,); a batch of N states (every argument but ``c`` with a
        leading N) gives each with a leading N (one C call per state). ``c``: the six
        constants of :func:`ctcgen.control.composite.constants`."""
        fname = "composite_update"
        if fname not in self._single:  # a float build leaves it out (its "left_out")
            why = next((f["why"] for f in self.manifest.get("left_out", ())
                        if f["name"] == fname), "not in this build")
            raise AttributeError(f"{self.name}_{fname}: {why}")
        nq, nb = self.nq, self._nb()
        const = np.ascontiguousarray(np.asarray(c, dtype=self.dtype))
        if const.shape != (6,):
            raise ValueError(f"{fname}: c must have shape (6,), got {const.shape}")
        shapes = {"q": (nq,), "qd": (nq,), "q_ref": (nq,), "qd_ref": (nq,), "qdd_ref": (nq,),
                  "u": (nq,), "pi_hat": (nb,), "P": (nb, nb), "Fp": (nq, nb), "Fr": (nq, nb),
                  "Fu": (nq,), "Yr": (nq, nb)}
        given = dict(zip(shapes, (q, qd, q_ref, qd_ref, qdd_ref, u, pi_hat, P, Fp, Fr, Fu, Yr),
                         strict=True))
        arrays, leads = [], set()
        for name, shape in shapes.items():
            x = np.asarray(given[name])
            if x.dtype.kind not in "fiu":
                raise TypeError(f"{fname}: {name} must be numeric, got dtype {x.dtype}")
            if x.shape[x.ndim - len(shape):] != shape or x.ndim - len(shape) not in (0, 1):
                raise ValueError(f"{fname}: {name} must have shape {shape} or (N, "
                                 f"{', '.join(map(str, shape))}), got {x.shape}")
            leads.add(x.shape[:x.ndim - len(shape)])
            arrays.append(np.ascontiguousarray(x, dtype=self.dtype))
        if len(leads) != 1:
            raise ValueError(f"{fname}: give all inputs as single states or all as one batch "
                             f"of N, got shapes {[a.shape for a in arrays]}")
        lead = leads.pop()
        out_shapes = ((nb,), (nb, nb), (nq, nb), (nq, nb), (nq,), (nq, nb), (nq,))
        outs = [np.empty((*lead, *shape), dtype=self.dtype) for shape in out_shapes]
        T = f"{self._ctype}[]"
        a = self._adaptive_struct(adaptive)
        cb = self._ffi.from_buffer(T, const)
        for k in range(lead[0] if lead else 1):
            ins = [self._ffi.from_buffer(T, np.ascontiguousarray(x[k] if lead else x))
                   for x in arrays]
            res = [o[k] if lead else o for o in outs]
            rc = self._single[fname](*self._pargs, a, cb, *ins,
                                     *(self._ffi.from_buffer(T, r, require_writable=True)
                                       for r in res))
            if rc != 0:
                raise KernelError(fname, rc)
        return tuple(outs)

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

    def simulate_composite(self, adaptive: Adaptive, composite: Any, q0: Any, qd0: Any,
                           pi_hat0: Any, q_ref: Any, qd_ref: Any, qdd_ref: Any,
                           disturbance: Any = None, *, dt: float, control_every: int = 1,
                           integrator: str = "rk4", saturate: bool = False,
                           plant: Kernel | None = None, t0: float = 0.0
                           ) -> tuple[np.ndarray, ...]:
        """The composite law in the C loop (``NAME_simulate_composite``; double builds
        only): returns t (n+1,), q, qd, u (n+1, nq) and pi_hat (n+1, nb). Arguments as
        :meth:`simulate_adaptive`, with ``composite`` a
        :class:`~ctcgen.control.composite.Composite` (its filter, weight, forgetting,
        bound and gain; its ``adaptive`` is not read: ``adaptive`` is). The estimator is
        updated every ``control_every`` steps (0 or 1: every step)."""
        from ctcgen.control.composite import Composite

        fname = "simulate_composite"
        if fname not in self._single:  # a float build leaves it out (its "left_out")
            why = next((f["why"] for f in self.manifest.get("left_out", ())
                        if f["name"] == fname), "not in this build")
            raise AttributeError(f"{self.name}_{fname}: {why}")
        if not isinstance(composite, Composite):
            raise TypeError(f"composite must be a ctcgen.control.composite.Composite, not "
                            f"{type(composite).__name__}")
        constants = np.array([composite.filter, composite.weight, composite.forgetting,
                              composite.k0, composite.gain], dtype=self.dtype)
        buf = self._ffi.from_buffer(f"{self._ctype}[]", constants)
        return self._run_loop(fname, lambda: [self._adaptive_struct(adaptive), buf],
                              q0, qd0, q_ref, qd_ref, qdd_ref, disturbance, dt=dt,
                              control_every=control_every, integrator=integrator,
                              saturate=saturate, plant=plant, t0=t0, pi_hat0=pi_hat0)
