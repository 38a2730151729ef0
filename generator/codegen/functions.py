"""The generated functions: one declarative entry per C function of ``NAME.h``.

Each :class:`KernelFunction` says everything about one function: its name, its
arguments (shape, direction, unit, doc line), the return codes it may give, how its
C body is written, the CasADi expression it evaluates (built from a
:class:`~ctcgen.model.formulation.Formulation`), the reference that verifies it and the scale
of its roundoff, and whether it is batched for Python. Everything else is derived
from :data:`TABLE`:

- the CasADi Functions (:func:`ctcgen.codegen.kernels.make_kernels`, :data:`SIGNATURES`);
- the manifest's function table (:func:`ctcgen.codegen.emit.function_table`), which the
  header, the cffi declarations, the batch wrappers and the Python package read;
- the methods of :class:`ctcgen.bindings.kernel.Kernel`;
- the rows of ``ctcgen verify`` (:func:`ctcgen.commands.verify.verify`).

The return codes and the integrators of ``NAME_simulate`` are defined once, in
:mod:`ctcgen.core.codes` (re-exported here), for C and Python alike.
docs/architecture.md says how to add a function. This module imports neither SymPy
nor CasADi.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from ..control.laws import LAW_IDS as LAW_IDS
from ..control.laws import LAWS as LAWS
from ..control.laws import Law as Law
from ..core.codes import ERROR_MESSAGES as ERROR_MESSAGES
from ..core.codes import INTEGRATOR_IDS as INTEGRATOR_IDS
from ..core.codes import INTEGRATORS as INTEGRATORS
from ..core.codes import RETURN_CODES as RETURN_CODES
from ..core.codes import Integrator as Integrator
from ..core.codes import ReturnCode as ReturnCode
from ..core.errors import UsageError

#: The reference trajectory's argument names, in the order every law takes them.
REFERENCE = ("q_ref", "qd_ref", "qdd_ref")


def _require(ok: bool, what: str) -> None:
    if not ok:
        raise ValueError(f"ctcgen.codegen.functions.TABLE: {what}")


#: Argument shapes. ``vector``: nq values; ``matrix``: nq x nq (or ``dims``), row-major;
#: ``gains``: a pointer to ``NAME_gains_t`` (kp and kv, each nq); ``robust``: a pointer to
#: ``NAME_robust_t`` (the robust law's constants); ``adaptive``: a pointer to
#: ``NAME_adaptive_t`` (the adaptive law's settings); ``options``: a pointer to
#: ``NAME_sim_options_t``; ``samples``: an array of samples whose length the call
#: decides (``doc`` then says the layout).
SHAPES = ("vector", "matrix", "gains", "robust", "adaptive", "options", "samples")
#: The shapes of a struct shared by every state of a batch (and passed first).
STRUCTS = ("gains", "robust", "adaptive")

#: The sizes arrays are made of: ``NAME_<SIZE>`` in C, ``kernel.sizes[size]`` in Python.
#: ``nq`` is the description's; any other is read from the CasADi output that has it
#: (e.g. a regressor's columns).
SIZES: dict[str, str] = {
    "nq": "Number of actuated joints (length of q, qd, qdd, u).",
    "np": "Number of dynamic parameters pi (columns of the regressor): 10 per body, 3 per joint.",
    "nb": "Number of base parameters pi_b (columns of the base regressor)."}


@dataclass(frozen=True)
class Arg:
    """One argument. ``doc`` may use {q_unit}, {u_unit}, {inertia_unit}, {name}, {NAME}
    and {n} (``NAME_NQ``); a vector's and a matrix's doc get their layout appended."""

    name: str
    direction: str  # "in" | "out"
    shape: str
    doc: str
    dims: tuple[str, ...] = ()  # sizes (of SIZES); default ("nq",) or ("nq", "nq")

    def __post_init__(self) -> None:
        _require(self.direction in ("in", "out") and self.shape in SHAPES, repr(self))
        if not self.dims and self.shape in ("vector", "matrix"):
            object.__setattr__(self, "dims", ("nq",) if self.shape == "vector" else ("nq", "nq"))
        _require(set(self.dims) <= set(SIZES), f"{self.name}: unknown size in {self.dims}")
        _require(len(self.dims) == {"vector": 1, "matrix": 2}.get(self.shape, 0),
                 f"{self.name}: dims {self.dims} do not fit shape {self.shape}")

    @property
    def python_name(self) -> str:
        """The name of the Python method's parameter (``gains`` for the C ``g``,
        ``robust`` for ``r``, ``adaptive`` for ``a``)."""
        return self.shape if self.shape in STRUCTS else self.name


@dataclass(frozen=True)
class Expression:
    """The CasADi Function a C function evaluates: named ``<prefix>_cg_<name>``, with SX
    inputs (each of length nq; ``kp``, ``kv`` come from a gains argument) and outputs
    (name, shape), built by ``build(formulation, x)`` where ``x`` maps input names to SX
    symbols. A formulation method may return a :class:`~ctcgen.model.formulation.Route`."""

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[tuple[str, str], ...]
    build: Callable[[Any, dict[str, Any]], Any]  # a tuple of SX, or a Route to one
    #: The formulation methods ``build`` calls that not every formulation has: a
    #: formulation without one of them does not provide this expression
    #: (:func:`ctcgen.codegen.kernels.make_kernels` skips it, :func:`~ctcgen.codegen.kernels.select`
    #: takes it from the sets that have it).
    optional: tuple[str, ...] = ()


@dataclass(frozen=True)
class Scale:
    """The physical scale of a sample of states, for roundoff thresholds: |M|, |g|,
    |qd| and |qdd| (max abs)."""

    m: float
    g: float
    v: float
    a: float


@dataclass(frozen=True)
class KernelFunction:
    """Everything about one generated C function ``NAME_<name>``.

    ``body`` names how its C body is written: ``casadi`` (check the pointers, evaluate
    ``expression`` into the outputs: the default, nothing to write in a template) or the
    name of a block in ``templates/bodies.c.j2``. ``verify``: ``states`` (compared at
    every sampled state), ``once`` (no state input), or None (not compared). The
    reference is the reference model's method of the same name (gains passed as kp, kv),
    unless ``reference`` is given: ``reference(ref, inputs)``. ``roundoff(scale)`` times
    64 eps is the difference that counts as zero for an output that vanishes
    identically (see :mod:`ctcgen.commands.verify`). ``python``: ``array`` (a
    :class:`~ctcgen.bindings.kernel.Kernel` method from the arguments) or ``custom``
    (written by hand in bindings/kernel.py).
    """

    name: str
    summary: str
    args: tuple[Arg, ...]
    returns: str
    details: tuple[str, ...] = ()
    body: str = "casadi"
    expression: Expression | None = None
    batch: bool = True
    python: str = "array"
    verify: str | None = "states"
    reference: Callable[[Any, dict[str, Any]], Any] | None = None
    roundoff: Callable[[Scale], float] | None = None
    codes: tuple[str, ...] = field(default=("OK", "ERR_ARGUMENT"))
    c_file: str = ""  # the C file that defines it: NAME<c_file>.c
    #: With ``--params runtime``, it takes ``const NAME_params_t *p`` first (every
    #: function of the model; not the gains, which depend on the settling times only).
    takes_params: bool = True
    #: Other functions of the table whose CasADi code a template body evaluates (e.g.
    #: the adaptive law: the base Slotine-Li regressor's and M's); its operation count is
    #: theirs, summed.
    uses: tuple[str, ...] = ()
    #: Its outputs apply M(q)^-1 (a solve with M): their roundoff grows with M's
    #: condition number, and so does the tolerance ``verify`` holds them to (see
    #: :func:`ctcgen.commands.verify.tolerance_per_state`).
    solves_m: bool = False
    #: ``verify`` compares it at this many of the sampled states (evenly spread, the
    #: edge states' last included) instead of all: for a reference that costs many
    #: regressor evaluations per state (None: all).
    verify_states: int | None = None
    #: A macro suffix: with ``NAME_<leave_out>`` defined, NAME.c leaves the function out
    #: (its declaration stays), for a function whose stack a small target cannot hold;
    #: the firmware example defines it ("": always defined).
    leave_out: str = ""
    #: The real types of the builds that hold it (a float build without it says so in
    #: its header and manifest, ``"left_out"``, and ``verify`` prints why: ``why_not``).
    precisions: tuple[str, ...] = ("double", "float")
    why_not: str = ""
    #: ``verify`` holds its outputs at each state to their first-order roundoff bound
    #: instead of the fixed tolerance: ``error_bound(ref, inputs, expected)`` gives, per
    #: state and output, the absolute error bound in units of the unit roundoff (N,
    #: outputs), NaN for an output held to the fixed tolerance (see
    #: :func:`ctcgen.commands.verify.bounded_tolerance`).
    error_bound: Callable[[Any, dict[str, Any], Any], Any] | None = None

    @property
    def inputs(self) -> tuple[Arg, ...]:
        return tuple(a for a in self.args if a.direction == "in")

    @property
    def outputs(self) -> tuple[Arg, ...]:
        return tuple(a for a in self.args if a.direction == "out")


def _reference_of(x: dict[str, Any]) -> tuple[Any, Any, Any]:
    """The reference trajectory's three inputs of ``x`` (:data:`REFERENCE`)."""
    q_ref, qd_ref, qdd_ref = REFERENCE
    return x[q_ref], x[qd_ref], x[qdd_ref]


def _ct(f: Any, x: dict[str, Any]) -> tuple[Any, ...]:
    from ..control.gains import auxiliary_input

    v = auxiliary_input(x["kp"], x["kv"], x["q"], x["qd"], *_reference_of(x))
    return (f.inverse_dynamics(x["q"], x["qd"], v),)


def _expression(built: Any) -> Any:
    """The SX of a formulation method's result (a Route's expression)."""
    return getattr(built, "expression", built)


def _derivatives(f: Any, x: dict[str, Any], inputs: tuple[str, ...], qdd: Any,
                 kp: Any = None, kv: Any = None) -> Any:
    """du/dq and du/dqd of the inverse dynamics at (q, qd, ``qdd``) where ``qdd`` may
    depend on q and qd (the law's auxiliary input v = ... - Kp q - Kv qd: then ``kp``
    and ``kv``), by the cheapest of three exact routes: both by CasADi's algorithmic
    differentiation (forward mode on the formulation's graph, CSE after); du/dqd in
    closed form, 2 C(q, qd) - du_f/dqd (- M Kv): C qd = sum Gamma_ijk qd_j qd_k with
    Gamma symmetric in j, k, so d(C qd)/dqd = 2 C; or, for a formulation with
    ``rnea_derivatives`` (the recursive one), both by the analytic recursion in
    body-local spatial algebra (:func:`ctcgen.model.recursive.rnea_derivatives`),
    - du_f/dqd (- M Kp, - M Kv). The inverse dynamics' (no ``kv``) of a formulation
    that is ``accurate`` (float builds, whose forward_dynamics_derivatives solves with
    M) takes AD: each row of du/dqd to a few units of roundoff of its own size, where
    the rows of 2 C (and of the recursion's composite inertias) for a small inertia
    carry the roundoff of the large ones (in float on the Kinova arm, 1500 u; M^-1
    du/dqd then 20 times less accurate; bench/float_accuracy.py)."""
    from ..model.formulation import cheapest

    names = (["p"] if "p" in x else []) + list(inputs)
    return cheapest([x[i] for i in names], names, _derivative_routes(f, x, qdd, kp, kv))


def _derivative_routes(f: Any, x: dict[str, Any], qdd: Any, kp: Any = None, kv: Any = None
                       ) -> dict[str, tuple[Any, Any]]:
    """The exact routes of :func:`_derivatives`, by name: (du/dq, du/dqd) each; built once
    per formulation (one that has ``cached``) and symbols where the law's gains take no
    part (the inverse dynamics' and forward_dynamics_derivatives' are the same)."""
    cached = getattr(f, "cached", None)
    if cached is None or kp is not None or kv is not None:
        return _build_derivative_routes(f, x, qdd, kp, kv)
    return cached("derivative_routes", (x["q"], x["qd"], qdd),
                  lambda: _build_derivative_routes(f, x, qdd))


def _build_derivative_routes(f: Any, x: dict[str, Any], qdd: Any, kp: Any = None,
                             kv: Any = None) -> dict[str, tuple[Any, Any]]:
    import casadi as ca

    q, qd = x["q"], x["qd"]
    u = _expression(f.inverse_dynamics(q, qd, qdd))
    du_dq = ca.jacobian(u, q)
    candidates = {"AD": (du_dq, ca.jacobian(u, qd))}
    if kv is not None or not getattr(f, "accurate", False):
        friction = ca.jacobian(_expression(f.friction_force(qd)), qd)
        closed = 2 * _expression(f.coriolis_matrix(q, qd)) - friction
        M = _expression(f.mass_matrix(q)) if kv is not None else None
        if M is not None:
            closed = closed - ca.mtimes(M, ca.diag(kv))
        candidates["AD, du/dqd = 2 C"] = (du_dq, closed)
        if hasattr(f, "rnea_derivatives"):
            dq, dqd = f.rnea_derivatives(q, qd, qdd)
            dqd = dqd - friction
            if M is not None:
                dq, dqd = dq - ca.mtimes(M, ca.diag(kp)), dqd - ca.mtimes(M, ca.diag(kv))
            candidates["analytic"] = (dq, dqd)
            # the recursion on other frames: the cheapest on the plain model, and on the
            # origins moved along the axes
            for variant, (d_q, d_qd) in f.rnea_derivatives_framed(q, qd, qdd):
                if M is None:
                    candidates[f"analytic, {variant}"] = (d_q, d_qd - friction)
                else:
                    candidates[f"analytic, {variant}"] = (
                        d_q - ca.mtimes(M, ca.diag(kp)),
                        d_qd - friction - ca.mtimes(M, ca.diag(kv)))
    return candidates


def _id_derivatives(f: Any, x: dict[str, Any]) -> Any:
    return _derivatives(f, x, ("q", "qd", "qdd"), x["qdd"])


def _forward_dynamics(f: Any, x: dict[str, Any]) -> Any:
    """forward_dynamics' expression, (qdd, pivots), by the cheapest of two exact routes
    (operation count after CSE, as emitted; a tie goes to the first):

    - ``cholesky``: M (the CRBA's, for the recursive formulation) and h, M's Cholesky
      factor L (L^T L along a branching tree) and qdd = M^-1 (u - h), by the operations
      of templates/c/_solve_spd.c.j2's loops (:func:`~ctcgen.model.formulation.cholesky_solve`);
      pivots: L's diagonal;
    - ``aba`` (the recursive formulation, double builds): the articulated-body algorithm
      (:func:`ctcgen.model.recursive.aba`); pivots: its D_i.

    Either way every pivot is > 0 exactly when M is positive definite (a NaN input
    gives NaN), which is what the C checks. A float build (``accurate``) keeps
    ``cholesky``, with the accurate M: its roundoff is what docs/firmware.md bounds."""
    from ..model.formulation import cheapest

    names = (["p"] if "p" in x else []) + ["q", "qd", "u"]
    return cheapest([x[i] for i in names], names, _fd_routes(f, x))


def _fd_routes(f: Any, x: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """The exact routes of :func:`_forward_dynamics`, by name: (qdd, pivots) each."""
    import casadi as ca

    from ..model.formulation import cholesky_solve

    q, qd, u = x["q"], x["qd"], x["u"]
    L, qdd = cholesky_solve(_expression(f.mass_matrix(q)),
                            u - _expression(f.nonlinear_effects(q, qd)), f.parents)
    candidates = {"cholesky": (qdd, ca.diag(L))}
    if hasattr(f, "forward_dynamics_aba") and not getattr(f, "accurate", False):
        candidates["aba"] = f.forward_dynamics_aba(q, qd, u)
    return candidates


def _fd_derivatives(f: Any, x: dict[str, Any]) -> Any:
    """forward_dynamics_derivatives' expression, one graph: the Cholesky factor L of M
    and qdd = M^-1 (u - h) by forward_dynamics' operations
    (:func:`~ctcgen.model.formulation.cholesky_solve`), then du/dq and du/dqd of the
    inverse dynamics at that qdd (differentiated with qdd an independent input, then
    qdd substituted), so that CSE evaluates what M, h and the derivatives share (the
    sines and cosines, the bodies' rotations and velocities) once, and the C makes one
    call instead of two. The route is the cheapest of :func:`_derivatives`'
    with M and h in the graph. Returns a Route to (L, du/dq, du/dqd)."""
    import casadi as ca

    from ..model.formulation import cheapest, cholesky_solve

    q, qd, qdd = x["q"], x["qd"], x["qdd"]
    L, solved = cholesky_solve(_expression(f.mass_matrix(q)),
                               x["u"] - _expression(f.nonlinear_effects(q, qd)), f.parents)
    candidates = {name: (L, *ca.substitute(list(d), [qdd], [solved]))
                  for name, d in _derivative_routes(f, x, qdd).items()}
    names = (["p"] if "p" in x else []) + ["q", "qd", "u"]
    return cheapest([x[i] for i in names], names, candidates)


def _ct_derivatives(f: Any, x: dict[str, Any]) -> Any:
    """du/dq and du/dqd of the control law at a fixed reference: the inverse dynamics'
    at qdd = v, through v (the chain rule: - M Kp, - M Kv)."""
    from ..control.gains import auxiliary_input

    v = auxiliary_input(x["kp"], x["kv"], x["q"], x["qd"], *_reference_of(x))
    return _derivatives(f, x, ("kp", "kv", "q", "qd", *REFERENCE), v,
                        kp=x["kp"], kv=x["kv"])


def _robust_row(ref: Any, x: dict[str, Any]) -> Any:
    """The reference's robust law: its inverse dynamics at v = a + dv (norms in the
    metric of the reference's M)."""
    from ..control.gains import robust_auxiliary

    v = robust_auxiliary(x["kp"], x["kv"], x["r"], ref.mass_matrix(x["q"]), x["q"], x["qd"],
                         *_reference_of(x))
    return ref.inverse_dynamics(x["q"], x["qd"], v)


def _adaptive_row(ref: Any, x: dict[str, Any]) -> Any:
    """The reference's Slotine-Li law (:func:`ctcgen.control.adaptive.law`): u (N, nq) and
    pi_hat_dot (N, nb) on its own base regressor; None for a reference without one (the
    SymPy reference has no regressor)."""
    if not hasattr(ref, "base_regressor_sl"):
        return None
    from ..control.adaptive import reference_torque

    return reference_torque(ref, x["a"], x["q"], x["qd"], *_reference_of(x),
                            x["pi_hat"])


def _composite_row(ref: Any, x: dict[str, Any]) -> Any:
    """The reference's composite update (:func:`ctcgen.control.composite.update` on the
    reference's own base Slotine-Li regressor and M): the seven outputs (N, ...); None for
    a reference without a regressor."""
    if not hasattr(ref, "base_regressor_sl"):
        return None
    from ..control.composite import reference_update

    return reference_update(ref, x["a"], x["c"], x["q"], x["qd"], *_reference_of(x), x["u"],
                            x["pi_hat"], x["P"], x["Fp"], x["Fr"], x["Fu"], x["Yr"])


def _composite_bound(ref: Any, x: dict[str, Any], expected: Any) -> Any:
    """Per state (N, 7) the roundoff bounds of the composite update's outputs in units
    of u (:func:`ctcgen.control.composite.roundoff_bounds`): pi_hat, P and e_p; NaN for
    the filters and Y_r (sums of regressor values: the fixed tolerance)."""
    import numpy as np

    from ..control.composite import reference_bounds

    b = reference_bounds(ref, x["a"], x["c"], x["q"], x["qd"], *_reference_of(x), x["u"],
                         x["pi_hat"], x["P"], x["Fp"], x["Fr"], x["Fu"], x["Yr"],
                         expected[0])
    out = np.full((b.shape[0], 7), np.nan)
    out[:, 0], out[:, 1], out[:, 6] = b[:, 0], b[:, 1], b[:, 2]
    return out


def _robust_default_row(ref: Any, x: dict[str, Any]) -> Any:
    """The build's robust constants from the reference: the sampled bound computed from
    each plant's own numpy Newton-Euler model (:func:`ctcgen.control.robust.reference_bounds`)
    at the build's samples (``x["sample"]``, the :class:`~ctcgen.codegen.plan.Sample` its
    manifest records)."""
    import numpy as np

    from ..control.robust import design, reference_bounds

    b = reference_bounds(ref.desc, x["sample"].robust)  # rounded as the build's (plan.robust_plan)
    r = design(ref.desc, None if b is None else b.rounded())
    return np.array([getattr(r, f) for f in r.FIELDS])


def _gains_row(ref: Any, x: dict[str, Any]) -> Any:
    """The reference gains for settling times ``t_s`` (kp then kv)."""
    import numpy as np

    from ..control.gains import gains

    g = gains(x["t_s"], ref.desc.controller.threshold)
    return np.concatenate([g.kp, g.kv])


def _default_gains_row(ref: Any, x: dict[str, Any]) -> Any:
    return _gains_row(ref, {"t_s": ref.desc.controller.settling_time})


def _default_adaptive_row(ref: Any, x: dict[str, Any]) -> Any:
    """The default adaptive settings recomputed from the numeric reference of the
    description (its M and Slotine-Li base regressor at the build's states, ``x["sample"]``,
    the :class:`~ctcgen.codegen.plan.Sample` its manifest records): lam, kd, gamma, then
    the box with an infinite bound read as +-1."""
    import dataclasses

    from ..control.adaptive import scaling, settings
    from ..model.recursive import RecursiveFormulation
    from ..model.reference import NumericReference

    desc = ref.desc
    num = NumericReference(desc)
    q, qd, qdd = x["sample"].q, x["sample"].qd, x["sample"].qdd
    # the reference's own base map, with pi's names (the box reads them)
    base = dataclasses.replace(num.base_parameters(),
                               names=RecursiveFormulation.of(desc).parameter_names())
    a = settings(scaling(base, num.mass_matrix(q),
                         num.base_regressor_sl(q, qd, qd, qdd)),
                 desc.controller.settling_time, desc.controller.threshold,
                 nominal=base.to_base(RecursiveFormulation.of(desc).parameters()))
    return adaptive_row(a)


def adaptive_row(a: Any) -> Any:
    """An :class:`~ctcgen.control.adaptive.Adaptive` as one row for ``verify``: lam, kd, gamma,
    lower, upper, leak, nominal, with an infinite bound as +-1."""
    import numpy as np

    return np.concatenate([a.lam, a.kd, a.gamma,
                           *(np.nan_to_num(np.asarray(b, dtype=float), posinf=1.0, neginf=-1.0)
                             for b in (a.lower, a.upper)), *a.leak_terms()])


def _method(name: str, inputs: tuple[str, ...], output: tuple[str, str],
            optional: bool = False) -> Expression:
    """The expression of the formulation's method ``name`` on ``inputs`` (one output);
    ``optional``: a method only some formulations have."""
    return Expression(name, inputs, (output,),
                      lambda f, x: (getattr(f, name)(*[x[i] for i in inputs]),),
                      (name,) if optional else ())


_q = Arg("q", "in", "vector", "joint positions [{q_unit}]")
_qd_r = Arg("qd_r", "in", "vector", "reference velocities [{q_unit}/s]")
_qdd_r = Arg("qdd_r", "in", "vector", "reference accelerations [{q_unit}/s^2]")
_adaptive = Arg("a", "in", "adaptive", "settings lambda, kd, gamma, lower, upper, leak, "
                "nominal (see {name}_default_adaptive)")
_qd = Arg("qd", "in", "vector", "joint velocities [{q_unit}/s]")
_qdd = Arg("qdd", "in", "vector", "joint accelerations [{q_unit}/s^2]")
#: The reference trajectory's arguments, as the laws take them (one sample) and as the
#: simulation loops take them (every sample).
_reference = tuple(Arg(n, "in", "vector", f"reference {what} [{{q_unit}}{unit}]")
                   for n, what, unit in zip(REFERENCE, ("positions", "velocities",
                                                        "accelerations"),
                                            ("", "/s", "/s^2"), strict=True))
_reference_samples = (
    Arg(REFERENCE[0], "in", "samples", "reference positions, (n_steps + 1)*{n}, row-major"),
    Arg(REFERENCE[1], "in", "samples", "reference velocities, same layout"),
    Arg(REFERENCE[2], "in", "samples", "reference accelerations, same layout"))
# What the C loops (simulate, simulate_adaptive, simulate_composite) share: the initial
# state, then the disturbance and the samples of the run; the estimating loops' estimates.
_start = (Arg("q0", "in", "vector", "initial positions [{q_unit}]"),
          Arg("qd0", "in", "vector", "initial velocities [{q_unit}/s]"))
_run = (Arg("disturbance", "in", "samples",
            "external efforts [{u_unit}] added to u, n_steps*{n}, or NULL"),
        Arg("t", "out", "samples", "sample times [s], n_steps + 1"),
        Arg("q", "out", "samples", "positions, (n_steps + 1)*{n}"),
        Arg("qd", "out", "samples", "velocities, (n_steps + 1)*{n}"),
        Arg("u", "out", "samples", "applied efforts, (n_steps + 1)*{n}"))
_pi_hat0 = Arg("pi_hat0", "in", "vector", "initial estimates of the base parameters",
               dims=("nb",))
_pi_hat = Arg("pi_hat", "out", "samples", "estimates, (n_steps + 1)*{NAME}_NB")
_OK = "{NAME}_OK, or {NAME}_ERR_ARGUMENT for a NULL pointer"

#: The public C API, in header order.
def _once(name: str, summary: str, args: tuple[Arg, ...],
          reference: Callable[[Any, dict[str, Any]], Any], returns: str = _OK,
          details: tuple[str, ...] = ()) -> KernelFunction:
    """The entry of a function with no state input, evaluated once (gains and a law's
    default settings): its body is the template of its own name, it is not batched, its
    ``Kernel`` method is written by hand, verify compares it once with ``reference``, and
    it takes no parameters ``p``."""
    return KernelFunction(name, summary, args, returns, details=details, body=name,
                          batch=False, python="custom", verify="once", reference=reference,
                          takes_params=False)


def _law_entry(law: Law) -> KernelFunction:
    """The kernel function of a law that brings its own (:class:`~ctcgen.control.laws.LawFunction`):
    CasADi's body, an array method, a verify row against the law's numpy reference."""
    e = law.function_entry
    assert e is not None
    args = tuple(Arg(*a) for a in e.args)
    inputs = tuple(n for a in args if a.direction == "in"
                   for n in (("kp", "kv") if a.shape == "gains" else (a.name,)))
    return KernelFunction(
        law.function, e.summary, args, _OK, details=e.details,
        expression=Expression(law.function, inputs,
                              tuple((a.name, a.shape) for a in args if a.direction == "out"),
                              e.build),
        reference=e.reference, roundoff=e.roundoff)


TABLE: tuple[KernelFunction, ...] = (
    KernelFunction(
        "inverse_dynamics",
        "Inverse dynamics: u = M(q) qdd + C(q, qd) qd + G(q) - u_f(qd).",
        (_q, _qd, _qdd, Arg("u", "out", "vector", "joint efforts [{u_unit}]")), _OK,
        details=("Same quantity as pinocchio.rnea, plus friction and armature.",),
        expression=_method("inverse_dynamics", ("q", "qd", "qdd"), ("u", "vector")),
        roundoff=lambda s: s.m * (s.a + s.v * s.v + s.g)),
    KernelFunction(
        "mass_matrix",
        "Mass matrix M(q), symmetric positive definite, armature on the diagonal.",
        (_q, Arg("M", "out", "matrix", "mass matrix [{inertia_unit}]")), _OK,
        details=("Full matrix (pinocchio.crba fills only the upper triangle).",),
        expression=_method("mass_matrix", ("q",), ("M", "matrix"))),
    KernelFunction(
        "coriolis_matrix",
        "Coriolis matrix C(q, qd) from the Christoffel symbols of M.",
        (_q, _qd, Arg("C", "out", "matrix", "Coriolis matrix [effort s/unit of q]")), _OK,
        details=("Mdot - 2 C is skew-symmetric; C qd holds the Coriolis and centrifugal",
                 "efforts. Same factorisation as pinocchio.computeCoriolisMatrix."),
        expression=_method("coriolis_matrix", ("q", "qd"), ("C", "matrix")),
        roundoff=lambda s: s.m * s.v),
    KernelFunction(
        "gravity_vector",
        "Gravity efforts G(q) = dV/dq (V: potential energy).",
        (_q, Arg("G", "out", "vector", "gravity efforts [{u_unit}]")), _OK,
        details=("Same quantity as pinocchio.computeGeneralizedGravity.",),
        expression=_method("gravity_vector", ("q",), ("G", "vector")),
        roundoff=lambda s: s.m * s.g),
    KernelFunction(
        "friction_force",
        "Friction u_f(qd) = -(viscous qd + coulomb sign(qd)), opposing motion.",
        (_qd, Arg("u_f", "out", "vector", "friction efforts [{u_unit}]")), _OK,
        expression=_method("friction_force", ("qd",), ("u_f", "vector"))),
    KernelFunction(
        "nonlinear_effects",
        "Nonlinear effects h(q, qd) = C(q, qd) qd + G(q) - u_f(qd).",
        (_q, _qd, Arg("h", "out", "vector", "efforts [{u_unit}]")), _OK,
        expression=_method("nonlinear_effects", ("q", "qd"), ("h", "vector")),
        roundoff=lambda s: s.m * (s.v * s.v + s.g)),
    KernelFunction(
        "forward_dynamics",
        "Forward dynamics: qdd = M(q)^-1 (u - C(q, qd) qd - G(q) + u_f(qd)).",
        (_q, _qd, Arg("u", "in", "vector", "joint efforts [{u_unit}]"),
         Arg("qdd", "out", "vector", "joint accelerations [{q_unit}/s^2]")),
        "{NAME}_OK; {NAME}_ERR_SINGULAR if M is not positive definite (qdd set to NaN); "
        "{NAME}_ERR_ARGUMENT for a NULL pointer",
        details=("By the route listed above: M by the composite-rigid-body algorithm and",
                 "its Cholesky factorisation, or the articulated-body algorithm, whichever",
                 "has fewer operations for this robot. Same quantity as pinocchio.aba, plus",
                 "friction and armature."),
        body="forward_dynamics", solves_m=True,
        expression=Expression("forward_dynamics", ("q", "qd", "u"),
                              (("qdd", "vector"), ("pivots", "vector")), _forward_dynamics),
        codes=("OK", "ERR_SINGULAR", "ERR_ARGUMENT")),
    KernelFunction(
        "inverse_dynamics_derivatives",
        "Derivatives of the inverse dynamics: du_dq = du/dq, du_dqd = du/dqd.",
        (_q, _qd, _qdd,
         Arg("du_dq", "out", "matrix", "du/dq, entry (i, j) = du_i/dq_j [{u_unit}/{q_unit}]"),
         Arg("du_dqd", "out", "matrix", "du/dqd [{u_unit} s/{q_unit}]")), _OK,
        details=("du/dqdd is M(q) ({NAME}_mass_matrix). Same quantities as",
                 "pinocchio.computeRNEADerivatives, plus friction and armature: viscous",
                 "friction adds diag(viscous) to du_dqd; Coulomb's sign(qd) adds nothing",
                 "(its derivative is taken as 0 everywhere, at qd = 0 too). Exact, no",
                 "finite differences: by the route listed above, algorithmic differentiation",
                 "of the inverse dynamics or the analytic recursion in body-local spatial",
                 "algebra (IDSVA's identities; docs/derivatives.md)."),
        expression=Expression("inverse_dynamics_derivatives", ("q", "qd", "qdd"),
                              (("du_dq", "matrix"), ("du_dqd", "matrix")), _id_derivatives),
        roundoff=lambda s: s.m * (s.a + s.v * s.v + s.g)),
    KernelFunction(
        "forward_dynamics_derivatives",
        "Derivatives of the forward dynamics: dqdd/dq, dqdd/dqd and dqdd/du = M^-1.",
        (_q, _qd, Arg("u", "in", "vector", "joint efforts [{u_unit}]"),
         Arg("dqdd_dq", "out", "matrix", "dqdd/dq [1/s^2]"),
         Arg("dqdd_dqd", "out", "matrix", "dqdd/dqd [1/s]"),
         Arg("M_inv", "out", "matrix", "dqdd/du = M(q)^-1 [per {inertia_unit}]")),
        "{NAME}_OK; {NAME}_ERR_SINGULAR if M is not positive definite (every output set to "
        "NaN); {NAME}_ERR_ARGUMENT for a NULL pointer",
        details=("At qdd = forward_dynamics(q, qd, u): dqdd_dq = -M^-1 du/dq, dqdd_dqd =",
                 "-M^-1 du/dqd (du/dq, du/dqd of {NAME}_inverse_dynamics_derivatives at",
                 "that qdd), M_inv = M^-1.",
                 "Same quantities as pinocchio.computeABADerivatives, plus friction and",
                 "armature (Coulomb friction: as for inverse_dynamics_derivatives). One",
                 "factorisation of M on the stack (Cholesky; L^T L along the tree where it",
                 "branches), then one pass of solves over the 3 NQ right-hand sides (du/dq,",
                 "du/dqd, the identity, whose zeros are skipped)."),
        body="forward_dynamics_derivatives", solves_m=True,
        expression=Expression("forward_dynamics_derivatives", ("q", "qd", "u"),
                              (("L", "matrix"), ("du_dq", "matrix"), ("du_dqd", "matrix")),
                              _fd_derivatives),
        codes=("OK", "ERR_SINGULAR", "ERR_ARGUMENT"),
        roundoff=lambda s: s.a + s.v * s.v + s.v + s.g),  # M^-1 du/dq, M^-1 du/dqd
    KernelFunction(
        "computed_torque",
        "Computed-torque law (eq. 2.10 of the note):",
        (Arg("g", "in", "gains", "gains kp, kv (see gains_from_settling_time)"), _q, _qd,
         *_reference,
         Arg("u", "out", "vector", "joint efforts [{u_unit}]")), _OK,
        details=("u = M(q) v + C(q, qd) qd + G(q) - u_f(qd),",
                 "v = qdd_ref - Kp (q - q_ref) - Kv (qd - qd_ref).",
                 "With an exact model every joint error e = q - q_ref obeys",
                 "e'' + kv e' + kp e = 0."),
        expression=Expression("computed_torque",
                              ("kp", "kv", "q", "qd", *REFERENCE),
                              (("u", "vector"),), _ct),
        roundoff=lambda s: s.m * (s.a + s.v * s.v + s.g)),
    KernelFunction(
        "computed_torque_derivatives",
        "Derivatives of the computed-torque law in the state: du/dq, du/dqd.",
        (Arg("g", "in", "gains", "gains kp, kv (see gains_from_settling_time)"), _q, _qd,
         *_reference,
         Arg("du_dq", "out", "matrix", "du/dq of the law [{u_unit}/{q_unit}]"),
         Arg("du_dqd", "out", "matrix", "du/dqd of the law [{u_unit} s/{q_unit}]")), _OK,
        details=("At a fixed reference: du_dq = du/dq(q, qd, v) - M(q) Kp and",
                 "du_dqd = du/dqd(q, qd, v) - M(q) Kv,",
                 "with du/dq, du/dqd those of the inverse dynamics at qdd = v (the",
                 "auxiliary input of computed_torque): the closed loop's linearisation in",
                 "the state, e.g. for gain scheduling or a stability analysis. The",
                 "derivatives with respect to the reference are M Kp, M Kv and M."),
        expression=Expression("computed_torque_derivatives",
                              ("kp", "kv", "q", "qd", *REFERENCE),
                              (("du_dq", "matrix"), ("du_dqd", "matrix")), _ct_derivatives),
        roundoff=lambda s: s.m * (s.a + s.v * s.v + s.g)),
    KernelFunction(
        "robust_torque",
        "Robust computed-torque law (Spong's Lyapunov redesign with a boundary layer):",
        (Arg("g", "in", "gains", "gains kp, kv > 0 (see gains_from_settling_time)"),
         Arg("r", "in", "robust", "the law's constants (see {name}_robust_t, robust_default)"),
         _q, _qd,
         *_reference,
         Arg("u", "out", "vector", "joint efforts [{u_unit}]")),
        "{NAME}_OK, or {NAME}_ERR_ARGUMENT (u unchanged) for a NULL pointer, a kp or kv that "
        "is not > 0, or constants out of range (alpha not in [0, 1), a phi < 0, epsilon not "
        "> 0); {NAME}_ERR_SINGULAR if M is not positive definite (u set to NaN)",
        details=("u = M(q) v + C(q, qd) qd + G(q) - u_f(qd), v = a + dv,",
                 "a = qdd_ref - Kp e - Kv e' (computed_torque's v), e = q - q_ref,",
                 "w_i = P12_i e_i + P22_i e'_i with P12 = sqrt(kp) / 2, P22 = sqrt(kp) / kv",
                 "(B^T P x, P of the error dynamics' Lyapunov equation, docs/control.md),",
                 "dv = -rho M^-1 w / max(|w|_M^-1, epsilon),",
                 "rho = (alpha |a|_M + phi0 + phi1 |qd|_M + phi2 |qd|_M^2) / (1 - alpha),",
                 "norms in the metric of M(q): |x|_M = sqrt(x^T M x), |w|_M^-1 =",
                 "sqrt(w^T M^-1 w) (so the constants do not depend on the joints' units).",
                 "Outside the boundary layer |w|_M^-1 > epsilon dv = -rho M^-1 w / |w|_M^-1;",
                 "inside it the linear -rho M^-1 w / epsilon, so u is continuous.",
                 "If the plant's acceleration is q'' = v + eta with |eta|_M <= rho, the",
                 "error is ultimately bounded, the bound shrinking with epsilon. With rho = 0",
                 "(a build without uncertainty: {NAME}_ROBUST_DEFAULT's phi and alpha are 0)",
                 "it is {name}_computed_torque, to roundoff."),
        body="robust_torque", reference=_robust_row,
        expression=Expression("mass_and_bias", ("q", "qd"), (("M", "matrix"), ("h", "vector")),
                              lambda f, x: (f.mass_matrix(x["q"]),
                                            f.nonlinear_effects(x["q"], x["qd"]))),
        roundoff=lambda s: s.m * (s.a + s.v * s.v + s.g)),
    *(_law_entry(law) for law in LAWS if law.function_entry is not None),
    KernelFunction(
        "regressor",
        "Regressor Y(q, qd, qdd) of the dynamic parameters: u = Y pi.",
        (_q, _qd, _qdd, Arg("Y", "out", "matrix", "regressor [{u_unit} per unit of each "
                            "parameter]", dims=("nq", "np"))), _OK,
        details=("pi (the banner lists its columns; {NAME}_DEFAULT_PARAMS holds the",
                 "description's values): per body m, m c, I about the body frame's origin",
                 "(pinocchio.Inertia.toDynamicParameters), then per joint viscous, Coulomb",
                 "and armature. Body columns: same as pinocchio.computeJointTorqueRegressor."),
        expression=_method("regressor", ("q", "qd", "qdd"), ("Y", "matrix"), optional=True),
        roundoff=lambda s: s.a + s.v * s.v + s.g),
    KernelFunction(
        "regressor_sl",
        "Slotine-Li regressor: Y pi = M(q) qdd_r + C(q, qd) qd_r + G(q) - u_f(qd).",
        (_q, _qd, _qd_r, _qdd_r,
         Arg("Y", "out", "matrix", "regressor (columns: pi, as for the regressor)",
             dims=("nq", "np"))), _OK,
        details=("For adaptive laws (Slotine and Li): C is the Christoffel matrix of",
                 "{NAME}_coriolis_matrix; the friction columns are qd, sign(qd), qdd_r."),
        expression=_method("regressor_sl", ("q", "qd", "qd_r", "qdd_r"), ("Y", "matrix"),
                           optional=True),
        roundoff=lambda s: s.a + s.v * s.v + s.g),
    KernelFunction(
        "base_regressor",
        "Base regressor Y_b(q, qd, qdd): u = Y_b pi_b, pi_b = the base parameters.",
        (_q, _qd, _qdd, Arg("Yb", "out", "matrix", "the base columns of the regressor",
                            dims=("nq", "nb"))), _OK,
        details=("The banner gives pi_b as combinations of pi (Gautier's numerical",
                 "method); {NAME}_DEFAULT_BASE_PARAMS holds the description's values."),
        expression=_method("base_regressor", ("q", "qd", "qdd"), ("Yb", "matrix"),
                           optional=True),
        roundoff=lambda s: s.a + s.v * s.v + s.g),
    KernelFunction(
        "base_regressor_sl",
        "Slotine-Li base regressor: Yb pi_b = M(q) qdd_r + C(q, qd) qd_r + G(q) - u_f(qd).",
        (_q, _qd, _qd_r, _qdd_r,
         Arg("Yb", "out", "matrix", "the base columns of the Slotine-Li regressor",
             dims=("nq", "nb"))), _OK,
        details=("The columns of {name}_regressor_sl that {name}_base_regressor keeps (the",
                 "same pi_b): what {name}_adaptive_torque evaluates. Friction columns: qd,",
                 "sign(qd); armature: qdd_r."),
        expression=_method("base_regressor_sl", ("q", "qd", "qd_r", "qdd_r"), ("Yb", "matrix"),
                           optional=True),
        roundoff=lambda s: s.a + s.v * s.v + s.g),
    KernelFunction(
        "adaptive_torque",
        "Slotine-Li adaptive law on the base parameters pi_b (docs/control.md):",
        (_adaptive, _q, _qd,
         *_reference,
         Arg("pi_hat", "in", "vector", "estimated base parameters (start from "
             "{NAME}_DEFAULT_BASE_PARAMS)", dims=("nb",)),
         Arg("u", "out", "vector", "joint efforts [{u_unit}]"),
         Arg("pi_hat_dot", "out", "vector", "d pi_hat / dt, per s (integrate it: pi_hat += "
             "T pi_hat_dot each period T, then clamp pi_hat to [lower, upper])",
             dims=("nb",))), _OK,
        details=("e = q - q_ref, s = (qd - qd_ref) + Lambda e, qd_r = qd_ref - Lambda e,",
                 "qdd_r = qdd_ref - Lambda (qd - qd_ref),",
                 "u = Yb(q, qd, qd_r, qdd_r) pi_hat - K_D(q) s, K_D(q) = D M(q) D,",
                 "D = diag(sqrt(a->kd)) (M the description's, {name}_mass_matrix: every",
                 "joint damped at the rate a->kd[i] at every q),"
                 "pi_hat_dot = -Gamma Yb(q, qd, qd_r, qdd_r)^T s - eps L (pi_hat - a->nominal),",
                 "eps = max_i |s_i| / lambda_i (the leak, e-modification; L = diag(a->leak)),",
                 "with each component that would leave the box [a->lower, a->upper] at its",
                 "face set to 0.",
                 "Lambda, Gamma: the diagonals a->lambda, a->gamma; Yb is",
                 "{name}_base_regressor_sl (evaluated on the stack, {NAME}_NQ*{NAME}_NB).",
                 "On a plant of this structure the error s and the estimation error obey",
                 "V' = -s^T K_D(q) s <= 0 for V = s^T M s / 2 + (pi_hat - pi_b)^T Gamma^-1",
                 "(pi_hat - pi_b) / 2 without the leak; with it, pi_hat stays bounded."),
        body="adaptive_torque", uses=("base_regressor_sl", "mass_matrix"), python="custom",
        reference=_adaptive_row,
        roundoff=lambda s: s.a + s.v * s.v + s.g),
    KernelFunction(
        "composite_update",
        "One sampled update of the composite adaptive law's estimator (docs/control.md):",
        (_adaptive,
         Arg("c", "in", "samples", "constants, 6: lam_f [1/s] (> 0), kappa (>= 0), l0 [1/s] "
             "(>= 0), k0 (> 0), T [s] (> 0), started (0 at the first update: F[Y_p] "
             "starts at Y_p, F[Y_r] is not stepped)"),
         _q, _qd, *_reference,
         Arg("u", "in", "vector", "the effort applied over the period [{u_unit}] (as "
             "{name}_adaptive_torque's u at this state and pi_hat)"),
         Arg("pi_hat", "in", "vector", "estimated base parameters", dims=("nb",)),
         Arg("P", "in", "matrix", "the least-squares gain, symmetric positive definite "
             "(start: c0 diag(a->gamma))", dims=("nb", "nb")),
         Arg("Fp", "in", "matrix", "F[Y_p], the filtered momentum regressor (read only "
             "when started)", dims=("nq", "nb")),
         Arg("Fr", "in", "matrix", "F[Y_r] (start: 0)", dims=("nq", "nb")),
         Arg("Fu", "in", "vector", "F[u], the filtered effort (start: 0)"),
         Arg("Yr", "in", "matrix", "the previous update's Y_r (read only when started)",
             dims=("nq", "nb")),
         Arg("pi_hat_next", "out", "vector", "the estimates after the update",
             dims=("nb",)),
         Arg("P_next", "out", "matrix", "P after the update", dims=("nb", "nb")),
         Arg("Fp_next", "out", "matrix", "F[Y_p] after the update", dims=("nq", "nb")),
         Arg("Fr_next", "out", "matrix", "F[Y_r] after the update", dims=("nq", "nb")),
         Arg("Fu_next", "out", "vector", "F[u] after the update"),
         Arg("Yr_next", "out", "matrix", "Y_r at this state (the next update's Yr)",
             dims=("nq", "nb")),
         Arg("e_p", "out", "vector", "the prediction error W_f pi_hat - F[u] before the "
             "update [{u_unit}]")),
        "{NAME}_OK; {NAME}_ERR_ARGUMENT for a NULL pointer or an invalid constant; "
        "{NAME}_ERR_SINGULAR if K_D(q) or the Woodbury matrix is not positive definite",
        details=("ctcgen.control.composite.update (its reference, compared by verify):",
                 "s, qd_r, qdd_r as {name}_adaptive_torque; Y_p, Y_r from nq + 4",
                 "evaluations of {name}_base_regressor_sl; F[Y_r] += T lam_f ((Yr + Y_r)",
                 "/ 2 - F[Y_r]) when started; W_f = lam_f (Y_p - F[Y_p]) + F[Y_r];",
                 "e_p = W_f pi_hat - F[u]; P <- P - G S^-1 G^T (G = P W_f^T, S =",
                 "K_D(q) / (kappa T) + W_f G, K_D(q) = D M(q) D) when kappa > 0;",
                 "pi_hat += T (-P (Yb^T s + kappa W_f^T K_D^-1 e_p) - eps L (pi_hat -",
                 "a->nominal)), brought into [a->lower, a->upper] in P^-1's metric; P *=",
                 "1 + T l0 max(0, 1 - rho(P) / k0), rho = max_b P_bb / gamma_b; F[Y_p] and",
                 "F[u] by Euler steps T lam_f (x - F[x]). No allocation: the stack holds",
                 "about (6 nq + 3 nb) nb reals. Outputs must not alias inputs.",
                 "With {NAME}_NO_COMPOSITE defined {name}.c leaves it out (the firmware",
                 "example does: its stack exceeds a small target's)."),
        body="composite_update", uses=("base_regressor_sl", "mass_matrix"), batch=False,
        python="custom", reference=_composite_row, verify_states=20, leave_out="NO_COMPOSITE",
        codes=("OK", "ERR_ARGUMENT", "ERR_SINGULAR"), precisions=("double",),
        why_not="the information step's cancellation leaves P's error at u |P|, which the "
        "rate P r amplifies by |P| |r| / |P r| (up to 1e5 on the hand); in float its "
        "roundoff bound exceeds the estimates (docs/control.md, \"Its verify row\")",
        error_bound=_composite_bound),
    _once(
        "gains_from_settling_time",
        "Gains for a settling time per joint: w0 = P / t_s, kp = w0^2, kv = 2 w0.",
        (Arg("t_s", "in", "vector", "settling times [s], each finite and > 0, and large "
             "enough that kp, kv are finite"),
         Arg("g", "out", "gains", "gains, written only on success")),
        _gains_row, "{NAME}_OK, or {NAME}_ERR_ARGUMENT (g unchanged)",
        ("P solves (1 + P) = threshold e^P with threshold = {threshold}: the error "
         "from rest stays below",
         "threshold times its initial value after t_s, with no overshoot.")),
    _once(
        "default_gains",
        "Gains for the description's settling times: t_s = [{t_s}] s.",
        (Arg("g", "out", "gains", "gains"),), _default_gains_row),
    _once(
        "robust_default",
        "The robust law's constants of this build: {NAME}_ROBUST_DEFAULT.",
        (Arg("r", "out", "robust", "the constants"),), _robust_default_row,
        details=("From the description's uncertainty (a sampled bound, not a proof; see",
                 "{name}_robust_t); without one, alpha = phi = 0: the plain law.")),
    _once(
        "default_adaptive",
        "Settings of {name}_adaptive_torque for the description's settling times:",
        (Arg("a", "out", "adaptive", "settings"),), _default_adaptive_row,
        details=("lambda = w0 = P / t_s (as {name}_gains_from_settling_time), kd = lambda",
                 "(K_D(q) = lambda M(q) for one settling time), gamma from the scale",
                 "of each base parameter's effect on the efforts (in M^-1's metric), the",
                 "box [0, inf) for base parameters no consistent model makes negative,",
                 "(-inf, inf) for the others, the leak's rates and, as its nominal values,",
                 "{NAME}_DEFAULT_BASE_PARAMS. The values and their derivation: manifest.json",
                 "(\"adaptive\") and docs/control.md.")),
    KernelFunction(
        "simulate",
        "Closed-loop simulation: this model's control law (opt->law) on a plant.",
        (Arg("opt", "in", "options", "step, length, control period, integrator, saturation, "
             "plant, law"),
         Arg("g", "in", "gains", "controller gains"),
         *_start, *_reference_samples, *_run),
        "{NAME}_OK; {NAME}_ERR_ARGUMENT for NULL pointers or invalid options; "
        "{NAME}_ERR_DIVERGED for a diverging state; the plant's code (e.g. "
        "{NAME}_ERR_SINGULAR) if it fails",
        details=("The plant (opt->plant, or this model's forward_dynamics when NULL) is",
                 "integrated with fixed steps opt->dt (RK4, semi-implicit Euler, or Euler",
                 "implicit in the joint damping: stable however stiff the damping). The",
                 "controller runs every opt->control_every steps with zero-order hold",
                 "(0: at every integrator stage, i.e. continuous control); with",
                 "opt->saturate, u is clamped to +-{NAME}_EFFORT_LIMIT per joint. The law:",
                 "one of the {NAME}_LAW_... above (default 0, {NAME}_LAW_COMPUTED_TORQUE), but",
                 "{NAME}_LAW_ADAPTIVE ({name}_simulate_adaptive) and {NAME}_LAW_COMPOSITE",
                 "({name}_simulate_composite); {NAME}_LAW_ROBUST needs",
                 "opt->robust. The reference and the disturbance are sampled at the start",
                 "of each step.",
                 "Sample k of every array is at t = opt->t0 + k opt->dt, k = 0..n_steps;",
                 "u[k] is the effort applied from sample k on (disturbance excluded).",
                 "On failure, samples after the failing step are set to NaN; a state",
                 "beyond +-{NAME}_SIM_BOUND (or not finite) stops it with "
                 "{NAME}_ERR_DIVERGED.",
                 "Defined in {name}_sim.c (firmware that runs only the law leaves it out)."),
        body="simulate", batch=False, python="custom", verify=None, c_file="_sim",
        codes=("OK", "ERR_SINGULAR", "ERR_ARGUMENT", "ERR_DIVERGED")),
    KernelFunction(
        "simulate_adaptive",
        "Closed-loop simulation of {name}_adaptive_torque on a plant, estimates included.",
        (Arg("opt", "in", "options", "as for {name}_simulate"),
         _adaptive,
         *_start, _pi_hat0, *_reference_samples, *_run, _pi_hat),
        "{NAME}_OK; {NAME}_ERR_ARGUMENT for NULL pointers or invalid options; "
        "{NAME}_ERR_DIVERGED for a diverging state or estimate; the plant's code if it fails",
        details=("As {name}_simulate, with the estimates pi_hat part of the state. In",
                 "continuous control (opt->control_every = 0) with RK4 they are integrated",
                 "with q and qd (the law at every stage); otherwise at each control update,",
                 "every T = opt->control_every opt->dt (or opt->dt), as firmware would: u",
                 "from pi_hat, then pi_hat += T pi_hat_dot. After each update pi_hat is",
                 "clamped to [a->lower, a->upper]. Sample k of pi_hat is the estimate at",
                 "t[k]; at a control update, the one u[k] is computed from.",
                 "Defined in {name}_sim.c."),
        body="simulate_adaptive", batch=False, python="custom", verify=None, c_file="_sim",
        codes=("OK", "ERR_SINGULAR", "ERR_ARGUMENT", "ERR_DIVERGED")),
    KernelFunction(
        "simulate_composite",
        "Closed-loop simulation of the composite adaptive law on a plant, estimates included.",
        (Arg("opt", "in", "options", "as for {name}_simulate"),
         _adaptive,
         Arg("constants", "in", "samples", "5: lam_f [1/s] (> 0), kappa (>= 0), l0 [1/s] "
             "(>= 0), k0 (> 0), c0 (> 0; P(0) = c0 diag(a->gamma))"),
         *_start, _pi_hat0, *_reference_samples, *_run, _pi_hat),
        "{NAME}_OK; {NAME}_ERR_ARGUMENT for NULL pointers or invalid options or constants; "
        "{NAME}_ERR_DIVERGED for a diverging state or estimate; {NAME}_ERR_SINGULAR from "
        "{name}_composite_update; the plant's code if it fails",
        details=("As {name}_simulate_adaptive, with the composite law's estimator: at each",
                 "control update, every T = opt->control_every opt->dt (0 or 1: every step),",
                 "u = {name}_adaptive_torque at pi_hat (clamped with opt->saturate), then",
                 "{name}_composite_update from that state and u (c[5] = 0 at the first",
                 "update). Its state (pi_hat, P, F[Y_p], F[Y_r], F[u], Y_r: NB^2 + 3 NQ NB",
                 "+ NB + NQ reals) is on the stack, twice (the update writes the next one),",
                 "plus {name}_composite_update's own. Sample k of pi_hat is the estimate",
                 "u[k] is computed from (before that update). ctcgen.control.composite.simulate",
                 "is its numpy reference. Defined in {name}_sim.c."),
        body="simulate_composite", batch=False, python="custom", verify=None, c_file="_sim",
        codes=("OK", "ERR_SINGULAR", "ERR_ARGUMENT", "ERR_DIVERGED"), precisions=("double",),
        why_not="it runs composite_update, which a float build leaves out (its "
        "information step's cancellation; docs/control.md, \"Its verify row\")"),
)



def derived(table: tuple[KernelFunction, ...]) -> tuple[
        dict[str, KernelFunction], tuple[Expression, ...],
        dict[str, tuple[tuple[str, ...], tuple[str, ...]]]]:
    """What the module derives from ``table``: the functions by name, the CasADi
    expressions, and per expression (input names, output names)."""
    expressions = tuple(fn.expression for fn in table if fn.expression is not None)
    return ({fn.name: fn for fn in table}, expressions,
            {e.name: (e.inputs, tuple(o for o, _ in e.outputs)) for e in expressions})


BY_NAME, EXPRESSIONS, SIGNATURES = derived(TABLE)


#: What a function needs beside its ``uses`` (whose CasADi code its body evaluates),
#: for ``build --functions`` (:func:`needs`): the functions whose values a build computes
#: it from (the robust constants from the regressor, the adaptive defaults from M and
#: the Slotine-Li base regressor) and, for the simulators, the plant (forward dynamics,
#: M for the implicit integrator) and the default law (``opt->law`` 0).
NEEDS: dict[str, tuple[str, ...]] = {
    "robust_default": ("regressor",),
    "default_adaptive": ("base_regressor_sl", "mass_matrix"),
    "simulate": ("forward_dynamics", "mass_matrix", "computed_torque"),
    "simulate_adaptive": ("forward_dynamics", "mass_matrix", "adaptive_torque"),
    "simulate_composite": ("forward_dynamics", "mass_matrix", "adaptive_torque",
                           "composite_update"),
    # verify draws its filter states from the base regressor's columns (its adaptive
    # struct comes with the struct argument)
    "composite_update": ("base_regressor",),
    # its gains come from the default settling times by that function's code
    "default_gains": ("gains_from_settling_time",),
}
#: The functions a struct argument of each shape brings along (how to fill it).
STRUCT_NEEDS: dict[str, tuple[str, ...]] = {
    "gains": ("gains_from_settling_time", "default_gains"),
    "robust": ("robust_default",),
    "adaptive": ("default_adaptive",),
}


def needs(fn: KernelFunction) -> tuple[str, ...]:
    """The functions ``fn`` directly needs in a build (:data:`NEEDS`, its ``uses``, and
    the functions that fill its struct arguments, :data:`STRUCT_NEEDS`), in table order."""
    wanted = {*fn.uses, *NEEDS.get(fn.name, ()),
              *(n for a in fn.inputs for n in STRUCT_NEEDS.get(a.shape, ()))} - {fn.name}
    return tuple(f.name for f in TABLE if f.name in wanted)


def closure(names: Iterable[str]) -> tuple[str, ...]:
    """``names`` and everything they need (:func:`needs`, transitively), in table order."""
    found: set[str] = set()
    todo = list(names)
    while todo:
        name = todo.pop()
        if name not in found:
            found.add(name)
            todo.extend(needs(BY_NAME[name]))
    return tuple(f.name for f in TABLE if f.name in found)


def roots(names: Iterable[str]) -> tuple[str, ...]:
    """The fewest of ``names`` whose :func:`closure` holds them all: those that no other
    of them needs (what to pass to ``--functions`` to build them again)."""
    given = list(names)
    needed = {n for g in given for n in closure(needs(BY_NAME[g]))}
    return tuple(n for n in given if n not in needed)


def selection(names: Iterable[str] | None, option: str = "--functions") -> tuple[str, ...] | None:
    """The functions a build asked for ``names`` makes (:func:`closure`), or None for
    every function (``names`` None). A name that is not a function of the table is a
    :class:`~ctcgen.core.errors.UsageError` of one line naming ``option``, the name, the
    closest valid name and the list."""
    if names is None:
        return None
    given = [n.strip() for n in names]
    for n in given:
        if n not in BY_NAME:
            import difflib

            close = difflib.get_close_matches(n, list(BY_NAME), n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            shown = repr(n) if n else "an empty name"
            raise UsageError(f"{option}: {shown} is not a generated function; {hint}"
                             f"choose from {', '.join(BY_NAME)}")
    if not given:
        raise UsageError(f"{option}: no function named; choose from {', '.join(BY_NAME)}")
    return closure(given)


def structs_first(fn: KernelFunction) -> tuple[Arg, ...]:
    """The leading struct arguments of ``fn`` (:data:`STRUCTS`: gains, robust constants)."""
    out = []
    for a in fn.inputs:
        if a.shape not in STRUCTS:
            break
        out.append(a)
    return tuple(out)


def _check_table() -> None:
    """The rules the derived artefacts rely on (checked at import: a wrong entry fails
    at once, with its name)."""
    codes = {c.name for c in RETURN_CODES}
    names = [fn.name for fn in TABLE]
    _require(len(set(names)) == len(names), "duplicate function names")
    _require(len({e.name for e in EXPRESSIONS}) == len(EXPRESSIONS), "duplicate expressions")
    known = {f.name: f for f in TABLE}
    for fn in TABLE:
        _require(set(fn.codes) <= codes, f"{fn.name}: unknown return code")
        _require(fn.verify in ("states", "once", None), f"{fn.name}: verify")
        _require(bool(fn.precisions) and set(fn.precisions) <= {"double", "float"}
                 and (len(fn.precisions) == 2 or bool(fn.why_not)),
                 f"{fn.name}: precisions (one left out needs why_not)")
        _require(fn.error_bound is None or (fn.verify == "states" and not fn.solves_m),
                 f"{fn.name}: error_bound needs verify='states' and no cond(M) tolerance")
        _require(fn.verify_states is None or (fn.verify == "states" and not fn.solves_m
                                              and fn.verify_states > 0),
                 f"{fn.name}: verify_states needs verify='states' and one tolerance")
        _require(fn.python in ("array", "custom"), f"{fn.name}: python")
        e = fn.expression
        if fn.body == "casadi":  # C arguments map onto the expression one to one
            _require(e is not None, f"{fn.name}: a casadi body needs an expression")
            assert e is not None
            ins = [n for a in fn.inputs
                   for n in (("kp", "kv") if a.shape == "gains" else (a.name,))]
            _require(tuple(ins) == e.inputs, f"{fn.name}: inputs differ from the expression's")
            _require(tuple(a.name for a in fn.outputs) == tuple(o for o, _ in e.outputs),
                     f"{fn.name}: outputs differ from the expression's")
        _require(all(n in known for n in NEEDS.get(fn.name, ())),
                 f"{fn.name}: needs a function that is not in the table")
        _require(all(u in known and known[u].expression is not None for u in fn.uses),
                 f"{fn.name}: uses a function that is not in the table or has no expression")
        if fn.python == "array":
            structs = structs_first(fn)
            _require(bool(fn.outputs)
                     and all(a.shape in ("vector", "matrix") for a in fn.outputs)
                     and len(fn.inputs) > len(structs)
                     and all(a.shape == "vector" and a.dims == ("nq",)
                             for a in fn.inputs[len(structs):]),
                     f"{fn.name}: an array method takes vectors of nq (gains and the robust "
                     "constants, if any, first) and returns vectors or matrices")


_check_table()
