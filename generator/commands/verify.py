"""Compiled kernels against independent references (used by ``ctcgen verify`` and the tests).

Two references, both independent of the CasADi recursive formulation that generates
the kernels for large robots:

- ``numeric``: the numpy Newton-Euler model of :mod:`ctcgen.model.reference` (seconds for
  any robot: the whole comparison at 1008 states takes about 1 s for a 6-joint chain
  and 4 s for a 12-joint one); always used.
- ``sympy``: the SymPy Euler-Lagrange model of :mod:`ctcgen.model.dynamics`, evaluated as
  derived. Its derivation grows steeply with the number of joints (measured on random
  chains, on a 2-core machine shared with other jobs: with C, 1 s at 2 joints, 9-37 s at
  3, 17-98 s at 4; M and G only, 2-6 s at 4 joints, 8-24 s at 5, 29-90 s at 6), so by
  default (``auto``) it is used up to SYMPY_MAX_NQ joints, with its symbolic C up to
  SYMPY_FULL_MAX_NQ and, between the two, C as the exact Christoffel derivative of the
  SymPy M (algorithmic differentiation of M in CasADi, not the kernels' formulation).

Error measure, per function: the largest over all sampled states of

    ||compiled - reference||_inf / max(||reference||_inf, floor)

where ``floor`` is 1e-3 times the largest ``||reference||_inf`` over the sample:
a normwise relative error that compares near-zero outputs (G at the bottom of a
pendulum, C with a straight elbow) absolutely, at 1e-3 of the function's scale,
instead of dividing roundoff by zero. Where a function vanishes identically (C of a
one-joint robot) even that scale is roundoff: differences below 64 eps times the
physical scale (see :func:`roundoff`) then count as zero, and the report says
"below roundoff" rather than print a 0 that would read as exact agreement.

Tolerance: TOLERANCE of the build's precision (1e-10 in double, 1e-4 in float), at every
state; except for the functions that solve with M(q) (``forward_dynamics``,
``forward_dynamics_derivatives``: ``solves_m`` in the kernel table), whose roundoff is
that of their inputs (M, h, du/dq, du/dqd: a few units u of roundoff, normwise) times
the condition number of M. At each state they are held to

    min(TOLERANCE_CAP, max(TOLERANCE, nq u cond(M(q))))

with u the unit roundoff (2^-53 in double, 2^-24 in float) and cond(M) = lambda_max /
lambda_min of the reference's M at that state: the first-order perturbation bound of a
solve, ||dx|| / ||x|| <= cond(M) (||dM|| / ||M|| + ||db|| / ||b||), with nq u for the
inputs' errors (the bound of an nq-term sum). It exceeds TOLERANCE only where M is badly
conditioned (in float, cond(M) above 1e-4 / (nq u), 280 for 6 joints; in double above
9e5 / nq); the cap (1e-2 in float, 1e-8 in double) keeps it a test: a wrong result is
off by O(1). On the Kinova arm (cond(M) up to 2.1e4 at 1008 states) the float kernel's
error is at most 0.16 u cond(M), and its own float inputs solved exactly in double give
about the same: the loss is the inputs' roundoff amplified by cond(M), not the solve
(docs/firmware.md, ``bench/float_accuracy.py``).

A function with an ``error_bound`` in the kernel table (``composite_update``, whose
information step cancels: docs/control.md, "Its verify row") is held per state and
output to that first-order roundoff bound over the output's scale, between the same
TOLERANCE and TOLERANCE_CAP (:func:`bounded_tolerance`); the report marks it ``+``. A
function the build does not have (``composite_update`` in a float build: the manifest's
"left_out") is not compared: the report says "not in a float build".
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..codegen.functions import TABLE, KernelFunction, Scale, adaptive_row
from ..codegen.plan import Sample, draw
from ..control.adaptive import Adaptive
from ..control.gains import Gains, Robust, auxiliary_input, lyapunov_blocks
from ..core.errors import UsageError
from ..description.robot import RobotDescription
from ..model.dynamics import Dynamics
from ..model.parameters import sampling_box
from ..model.reference import NumericReference, forward_dynamics_derivatives

TOLERANCE = {"double": 1e-10, "float": 1e-4}
#: Unit roundoff of each precision (half the machine epsilon).
UNIT_ROUNDOFF = {"double": 2.0 ** -53, "float": 2.0 ** -24}
#: The largest tolerance of a function that solves with M, however badly conditioned M
#: is: beyond it the comparison would no longer tell a right result from a wrong one.
TOLERANCE_CAP = {"double": 1e-8, "float": 1e-2}
#: ``auto`` derives the SymPy reference up to this many joints ...
SYMPY_MAX_NQ = 4
#: ... and its C symbolically (Christoffel symbols in SymPy) up to this many.
SYMPY_FULL_MAX_NQ = 2
REFERENCE_POLICIES = ("auto", "numeric", "sympy")


class Reference:
    """Numeric evaluation of a :class:`Dynamics` model, vectorised over states (N, nq).

    The SymPy expressions are evaluated exactly as derived, through CasADi's virtual
    machine (one node per SymPy node; no simplification). When the model was derived
    without C (large robots), C is the Christoffel matrix of the SymPy M, with the
    derivatives of M taken exactly by algorithmic differentiation:
    C = (Mdot + J - J^T) / 2, J = d(M qd)/dq.
    """

    label = "sympy"

    def __init__(self, dyn: Dynamics):
        import casadi as ca

        from ..model.translate import SympyToCasadi

        self.dyn = dyn
        self.nq = n = dyn.nq
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        tr = SympyToCasadi({**{s: q[i] for i, s in enumerate(dyn.q)},
                            **{s: qd[i] for i, s in enumerate(dyn.qd)}})
        M = tr.matrix(dyn.M)
        if dyn.C is not None:
            C = tr.matrix(dyn.C)
        else:
            J = ca.jacobian(ca.mtimes(M, qd), q)
            C = 0.5 * (ca.jtimes(M, q, qd) + J - J.T)
        self._M = ca.Function("M", [q], [M])
        self._C = ca.Function("C", [q, qd], [C])
        self._G = ca.Function("G", [q], [tr.matrix(dyn.G)])
        self._u_f = ca.Function("u_f", [qd], [tr.matrix(dyn.u_f)])
        # the four at once, for the dynamics of a state (the reference simulator calls it
        # at every stage of every step): the same expressions, one call instead of four
        self._MCGU = ca.Function("MCGu_f", [q, qd], [M, C, tr.matrix(dyn.G),
                                                     tr.matrix(dyn.u_f)])
        self._V = ca.Function("V", [q], [tr(dyn.V)])
        # the derivatives: CasADi's AD of this model's u = M qdd + C qd + G - u_f (the
        # law's through its auxiliary input), not of the kernels' formulation
        qdd, kp, kv, q_ref, qd_ref, qdd_ref = (ca.SX.sym(s, n) for s in (
            "qdd", "kp", "kv", "q_ref", "qd_ref", "qdd_ref"))

        def u_of(a: Any) -> Any:
            return ca.mtimes(M, a) + ca.mtimes(C, qd) + tr.matrix(dyn.G) - tr.matrix(dyn.u_f)

        u = u_of(qdd)
        self._dID = ca.Function("dID", [q, qd, qdd], [ca.jacobian(u, q), ca.jacobian(u, qd)])
        law = u_of(auxiliary_input(kp, kv, q, qd, q_ref, qd_ref, qdd_ref))
        self._dCT = ca.Function("dCT", [kp, kv, q, qd, q_ref, qd_ref, qdd_ref],
                                [ca.jacobian(law, q), ca.jacobian(law, qd)])
        self.what = ("SymPy Lagrangian M, C, G" if dyn.C is not None else
                     "SymPy Lagrangian M, G (C: exact Christoffel derivative of that M)")

    @property
    def desc(self) -> RobotDescription:
        return self.dyn.desc

    @staticmethod
    def _eval(f, *xs: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
        """Evaluate ``f`` at N states; matrices come back as (N, rows, cols)."""
        return Reference._eval_all(f, *xs)[0]

    @staticmethod
    def _eval_all(f, *xs: np.ndarray) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
        """Every output of ``f`` at N states, each (N, rows, cols)."""
        xs2 = [np.atleast_2d(np.asarray(x, dtype=float)) for x in xs]
        n = max(x.shape[0] for x in xs2)
        xs2 = [np.broadcast_to(x, (n, x.shape[1])) for x in xs2]
        # one state (the reference simulator's steps): f itself, which is what map(1) calls
        outs = (f if n == 1 else f.map(n))(*[x.T for x in xs2])  # each (rows, cols * N)
        outs = [outs] if f.n_out() == 1 else list(outs)
        return [np.array(o).reshape(f.size1_out(k), n, f.size2_out(k)).transpose(1, 0, 2)
                for k, o in enumerate(outs)]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self._eval(self._M, q)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._eval(self._C, q, qd)

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        return self._eval(self._G, q)[..., 0]

    def friction_force(self, qd: np.ndarray) -> np.ndarray:
        return self._eval(self._u_f, qd)[..., 0]

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        return self._eval(self._V, q)[..., 0, 0]

    def _dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M (N, nq, nq) and the nonlinear effects C qd + G - u_f (N, nq), from one call."""
        M, C, G, u_f = self._eval_all(self._MCGU, q, qd)
        return M, np.einsum("nij,nj->ni", C, qd) + G[..., 0] - u_f[..., 0]

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._dynamics(q, qd)[1]

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        M, h = self._dynamics(q, qd)
        return np.einsum("nij,nj->ni", M, qdd) + h

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        M, h = self._dynamics(q, qd)
        return np.linalg.solve(M, (u - h)[..., None])[..., 0]

    def computed_torque(self, kp: np.ndarray, kv: np.ndarray, q: np.ndarray, qd: np.ndarray,
                        q_ref: np.ndarray, qd_ref: np.ndarray, qdd_ref: np.ndarray) -> np.ndarray:
        v = auxiliary_input(kp, kv, q, qd, q_ref, qd_ref, qdd_ref)
        return self.inverse_dynamics(q, qd, v)

    def inverse_dynamics_derivatives(self, q: np.ndarray, qd: np.ndarray,
                                     qdd: np.ndarray) -> tuple[np.ndarray, ...]:
        return tuple(self._eval_all(self._dID, q, qd, qdd))

    def forward_dynamics_derivatives(self, q: np.ndarray, qd: np.ndarray,
                                     u: np.ndarray) -> tuple[np.ndarray, ...]:
        return forward_dynamics_derivatives(self, q, qd, u)

    def computed_torque_derivatives(self, kp: np.ndarray, kv: np.ndarray, q: np.ndarray,
                                    qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
                                    qdd_ref: np.ndarray) -> tuple[np.ndarray, ...]:
        return tuple(self._eval_all(self._dCT, kp, kv, q, qd, q_ref, qd_ref, qdd_ref))


def sample_states(model: Dynamics | RobotDescription, n: int,
                  seed: int = 0) -> dict[str, np.ndarray]:
    """``n`` random states within joint limits (or +-pi rad / +-0.5 m), then edge states:
    zero velocity, zero acceleration, large angles (+-10 rad) on unbounded revolute joints.
    Also the Slotine-Li inputs qd_r (qd plus up to +-0.5) and qdd_r."""
    rng = np.random.default_rng(seed)
    desc = model.desc if isinstance(model, Dynamics) else model
    joints = desc.actuated
    nq = desc.nq
    lo, hi = sampling_box(joints)
    q = rng.uniform(lo, hi, (n, nq))
    qd = rng.uniform(-3, 3, (n, nq))
    qdd = rng.uniform(-10, 10, (n, nq))
    edges_q = [np.zeros(nq), lo, hi, np.where([j.type == "revolute" and not np.isfinite(j.lower)
                                                 for j in joints], 10.0, (lo + hi) / 2)]
    eq = np.array(edges_q)
    e = len(eq)
    q = np.vstack([q, eq, eq])
    qd = np.vstack([qd, np.zeros((e, nq)), rng.uniform(-3, 3, (e, nq))])
    qdd = np.vstack([qdd, np.zeros((e, nq)), np.zeros((e, nq))])
    n_all = q.shape[0]
    q_ref = q + rng.uniform(-0.5, 0.5, (n_all, nq))
    qd_ref = rng.uniform(-1, 1, (n_all, nq))
    qdd_ref = rng.uniform(-5, 5, (n_all, nq))
    u = rng.uniform(-5, 5, (n_all, nq))
    # the Slotine-Li reference motion, near the state's (drawn last: the rest is unchanged)
    qd_r = qd + rng.uniform(-0.5, 0.5, (n_all, nq))
    qdd_r = rng.uniform(-10, 10, (n_all, nq))
    return {"q": q, "qd": qd, "qdd": qdd, "u": u, "q_ref": q_ref, "qd_ref": qd_ref,
            "qdd_ref": qdd_ref, "qd_r": qd_r, "qdd_r": qdd_r}


def relative_error(got: np.ndarray, want: np.ndarray, atol: float = 0.0) -> float:
    """The normwise relative error described in this module's docstring. Differences
    up to ``atol`` count as roundoff (zero): for outputs that vanish identically (C of
    a one-joint robot), where the relative error of roundoff would be meaningless."""
    return _relative(got, want, atol)


def condition_numbers(M: np.ndarray) -> np.ndarray:
    """cond_2(M) = lambda_max / lambda_min of each symmetric positive definite M
    (N, nq, nq), shape (N,); inf where M is not positive definite."""
    ev = np.linalg.eigvalsh(np.asarray(M, dtype=float))
    return np.where(ev[:, 0] > 0, ev[:, -1] / np.where(ev[:, 0] > 0, ev[:, 0], 1.0), np.inf)


def tolerance_per_state(cond: np.ndarray, nq: int, precision: str) -> np.ndarray:
    """The tolerance of a function that solves with M at states where M has condition
    number ``cond`` (N,): min(TOLERANCE_CAP, max(TOLERANCE, nq u cond)), see the module
    docstring."""
    u = UNIT_ROUNDOFF[precision]
    return np.minimum(TOLERANCE_CAP[precision],
                      np.maximum(TOLERANCE[precision], nq * u * np.asarray(cond, dtype=float)))


def bounded_tolerance(bound: np.ndarray, want: Any, precision: str) -> tuple[Any, ...]:
    """The tolerance per output and state of a function with an ``error_bound`` (the
    kernel table's): each output's first-order roundoff bound ``bound`` (N, outputs;
    in units of u, NaN: the fixed tolerance) divided by the output's scale as the error
    measure takes it (max(|reference|_inf, floor)), then min(TOLERANCE_CAP,
    max(TOLERANCE, u bound / scale)), as for the functions that solve with M."""
    u, fixed, cap = UNIT_ROUNDOFF[precision], TOLERANCE[precision], TOLERANCE_CAP[precision]
    outs: list[Any] = []
    for k, w in enumerate(want):
        b = bound[:, k]
        if np.all(np.isnan(b)):
            outs.append(fixed)
            continue
        scale = np.max(np.abs(np.asarray(w).reshape(w.shape[0], -1)), axis=1)
        floor = max(1e-3 * float(np.max(scale)), np.finfo(float).tiny)
        outs.append(np.minimum(cap, np.maximum(fixed, np.where(
            np.isnan(b), fixed, u * b / np.maximum(scale, floor)))))
    return tuple(outs)


def _compare(got: Any, want: Any, atol: float, tolerance: Any) -> tuple[float, bool]:
    """(error, below roundoff) of :func:`_check`."""
    err, flag, _ = _check(got, want, atol, tolerance)
    return err, flag


def _check(got: Any, want: Any, atol: float, tolerance: Any) -> tuple[float, bool, float]:
    """:func:`_check_one`, of one output or the worst of several (each output compared
    at its own scale, and with its own tolerance where ``tolerance`` is a tuple)."""
    if not isinstance(got, tuple):
        return _check_one(got, want, atol, tolerance)
    tols = tolerance if isinstance(tolerance, tuple) else (tolerance,) * len(got)
    results = [_check_one(g, w, atol, t) for g, w, t in zip(got, want, tols, strict=True)]
    return (max(e for e, _, _ in results), all(flag for _, flag, _ in results),
            max(m for _, _, m in results))


def _check_one(got: np.ndarray, want: np.ndarray, atol: float,
               tolerance: float | np.ndarray) -> tuple[float, bool, float]:
    """(error, below roundoff, margin) for the report; ``tolerance`` is one number or
    one per state, and the margin is the largest error / tolerance over the states (the
    output passes when it is at most 1). The error is the plain relative error (no
    ``atol``) when that is within ``tolerance``: a meaningful number. Otherwise it is
    the error with differences up to ``atol`` counted as zero, as in
    :func:`relative_error`; when that leaves nothing (every difference is within
    roundoff, on an output that vanishes identically) the flag is True and the report
    prints "below roundoff" instead of a misleading 0."""
    plain = _relative_states(got, want, 0.0)
    if np.all(plain <= tolerance):
        return float(np.max(plain)), False, float(np.max(plain / tolerance))
    err = _relative_states(got, want, atol)
    worst = float(np.max(err))
    return worst, worst == 0.0, float(np.max(err / tolerance))


def _relative(got: np.ndarray, want: np.ndarray, atol: float) -> float:
    return float(np.max(_relative_states(got, want, atol)))


def _relative_states(got: np.ndarray, want: np.ndarray, atol: float) -> np.ndarray:
    """The relative error of each state (N,); inf where it is not finite."""
    n = want.shape[0]
    g, w = got.reshape(n, -1).astype(float), want.reshape(n, -1)
    scale = np.max(np.abs(w), axis=1)
    floor = max(1e-3 * float(np.max(scale)), np.finfo(float).tiny)
    diff = np.max(np.abs(g - w), axis=1)
    diff = np.where(diff <= atol, 0.0, diff)
    err = diff / np.maximum(scale, floor)
    return np.where(np.isfinite(err), err, np.inf)


def roundoff(reference: Reference | NumericReference, q: np.ndarray, qd: np.ndarray,
             qdd: np.ndarray | None = None) -> dict[str, float]:
    """Absolute roundoff thresholds from the physical scale of the sample: 64 eps times
    each function's ``roundoff(scale)`` of the kernel table (e.g. |M| |qd| for C, |M| |g|
    for G, |M| (|qdd| + |qd|^2 + |g|) for the efforts)."""
    eps = 64 * np.finfo(float).eps
    scale = Scale(m=float(np.max(np.abs(reference.mass_matrix(q)))),
                  g=float(np.linalg.norm(reference.desc.gravity)),
                  v=float(np.max(np.abs(qd))),
                  a=float(np.max(np.abs(qdd))) if qdd is not None else 0.0)
    return {fn.name: eps * fn.roundoff(scale) for fn in TABLE if fn.roundoff is not None}


def verify_robust(inputs: dict[str, Any], precision: str, M: np.ndarray) -> Robust:
    """Robust constants that exercise every branch of robust_torque at the sampled states
    (a build's own are zero without an uncertainty): rho > 0 growing with |a| and |qd|,
    and epsilon the median |w|_M^-1 of the states (M (N, nq, nq): the mass matrix at
    them), so that half of them lie inside the boundary layer and half outside."""
    _, p12, p22 = lyapunov_blocks(inputs["kp"][0], inputs["kv"][0])
    w = p12 * (inputs["q"] - inputs["q_ref"]) + p22 * (inputs["qd"] - inputs["qd_ref"])
    w2 = np.sum(w * np.linalg.solve(M, w[..., None])[..., 0], axis=1)
    epsilon = float(np.median(np.sqrt(np.maximum(w2, 0.0))))
    if precision == "float":
        epsilon = float(np.float32(epsilon))
    return Robust(0.25, 2.0, 0.5, 0.125, epsilon)


#: The functions ``verify`` compares, in header order.
FUNCTIONS = tuple(fn.name for fn in TABLE if fn.verify is not None)


def _states_of(fn: KernelFunction, inputs: dict[str, Any], n: int) -> dict[str, Any]:
    """``inputs`` at the states ``fn`` is compared at (``fn.verify_states`` of the ``n``,
    evenly spread with the last included; all when None): its vector and matrix inputs
    sliced, the rest as they are."""
    if fn.verify_states is None or fn.verify_states >= n:
        return inputs
    pick = np.unique(np.linspace(0, n - 1, fn.verify_states).round().astype(int))
    return {**inputs, **{a.name: np.asarray(inputs[a.name])[pick] for a in fn.inputs
                         if a.shape in ("vector", "matrix")}}


def _kernel_value(kernel: Any, fn: KernelFunction, inputs: dict[str, Any]) -> Any:
    """The kernel's value of ``fn``: an array, or a tuple of arrays for a function with
    several outputs (compared one by one)."""
    out = getattr(kernel, fn.name)(*[inputs[a.name] for a in fn.inputs])
    if isinstance(out, Gains):
        out = np.concatenate([out.kp, out.kv])
    if isinstance(out, Robust):
        out = np.array([getattr(out, f) for f in out.FIELDS])
    if isinstance(out, Adaptive):
        out = adaptive_row(out)
    if isinstance(out, tuple):
        return tuple(np.asarray(o) for o in out)
    return np.asarray(out) if fn.verify == "states" else np.asarray(out)[None]


def build_sample(kernel: Any, desc: RobotDescription) -> Sample:
    """The states the build's plan evaluated its analyses at (the manifest's "sample",
    drawn again; a manifest written before it existed: the plan's default draw), where
    the rows of the defaults (robust constants, adaptive settings) evaluate the
    reference."""
    entry = kernel.manifest.get("sample")
    return draw(desc) if entry is None else Sample.from_manifest(entry, desc)


def _adaptive_inputs(kernel: Any, n: int, seed: int) -> dict[str, Any]:
    """The adaptive law's inputs: the kernel's default settings ``a`` and, per state,
    estimates ``pi_hat`` of the base parameters, the description's times factors
    uniform in [0.5, 1.5] (drawn from their own generator: the states are unchanged)."""
    a = kernel.default_adaptive()
    pi_b = kernel.base_parameters.to_base(kernel.default_params)
    rng = np.random.default_rng([seed, 16])
    pi_hat = pi_b * rng.uniform(0.5, 1.5, (n, pi_b.size))
    if kernel.manifest["real"] == "float":
        pi_hat = pi_hat.astype(np.float32).astype(float)
    return {"a": a, "pi_hat": pi_hat}


def _composite_inputs(kernel: Any, inputs: dict[str, Any], seed: int) -> dict[str, Any]:
    """The composite update's inputs beyond the adaptive law's (``a``, ``pi_hat``, the
    states, the efforts ``u``): the constants ``c`` (the default filter, weight and
    bound, a forgetting rate of 1/s so that its branch runs, T = 1 ms, started), and per
    state a gain P = D (I + R R^T / nb) D, D = diag(sqrt(c0 gamma)) (symmetric positive
    definite, correlated), filter states F[Y_p], F[Y_r], previous Y_r of the regressor's
    scale (its base columns at the state, times factors uniform in [0.5, 1.5]) and
    F[u] = u times such factors (drawn from their own generator: the rest is unchanged)."""
    from ..control.composite import composite, constants

    a = inputs["a"]
    law = composite(a, forgetting=1.0)
    n, nq = inputs["q"].shape
    nb = inputs["pi_hat"].shape[1]
    rng = np.random.default_rng([seed, 23])
    d = np.sqrt(law.gain * np.asarray(a.gamma, dtype=float))
    R = rng.standard_normal((n, nb, nb))
    P = d[:, None] * (np.eye(nb) + R @ R.transpose(0, 2, 1) / nb) * d[None, :]
    Yb = np.asarray(kernel.base_regressor(inputs["q"], inputs["qd"], inputs["qdd"]))
    out = {"c": constants(law, 1e-3, True), "P": P, "Fu": inputs["u"] * rng.uniform(
        0.5, 1.5, (n, nq))}
    for name in ("Fp", "Fr", "Yr"):
        out[name] = Yb * rng.uniform(0.5, 1.5, Yb.shape)
    if kernel.manifest["real"] == "float":
        out = {k: v.astype(np.float32).astype(float) for k, v in out.items()}
    return out


def _reference_value(ref: Any, fn: KernelFunction, inputs: dict[str, Any]) -> Any:
    """The reference's value of ``fn``: ``fn.reference`` if the table gives one, else the
    reference model's method of the same name (gains passed as kp, kv)."""
    if fn.reference is not None:
        out = fn.reference(ref, inputs)
        if out is None:
            return None
    else:
        args = [x for a in fn.inputs for x in
                ((inputs["kp"], inputs["kv"]) if a.shape == "gains" else (inputs[a.name],))]
        out = getattr(ref, fn.name)(*args)
    if isinstance(out, tuple):
        return tuple(np.asarray(o) for o in out)
    return np.asarray(out) if fn.verify == "states" else np.asarray(out)[None]


@dataclass(frozen=True)
class ReferenceUsed:
    """One reference of a run: its label (``numeric``, ``sympy``), what it is, why it was
    used (or skipped: ``seconds`` is then None) and the seconds it took to set up."""

    label: str
    what: str
    why: str
    seconds: float | None

    def line(self) -> str:
        if self.seconds is None:
            return f"reference {self.label}: not used: {self.why}"
        return f"reference {self.label}: {self.what}; {self.why} ({self.seconds:.2f} s)"


@dataclass(frozen=True)
class VerifyReport:
    """Max relative error per function (the worst over the references), the tolerance,
    the number of states; per reference its errors, and which ones were below roundoff."""

    errors: dict[str, float]
    tolerance: float
    states: int
    by_reference: dict[str, dict[str, float]] = field(default_factory=dict)
    below_roundoff: dict[str, frozenset[str]] = field(default_factory=dict)
    references: tuple[ReferenceUsed, ...] = ()
    seconds: float = 0.0  # comparison time (evaluating kernels and references)
    #: per function, the largest error / tolerance over the states (at most 1: ok); a
    #: function missing here is held to ``tolerance`` at every state
    margins: dict[str, float] = field(default_factory=dict)
    #: the functions held to a tolerance per state (they solve with M; see
    #: tolerance_per_state), with the largest such tolerance of the sample
    scaled: dict[str, float] = field(default_factory=dict)
    #: what set those tolerances: the largest cond(M) of the sample, nq, the unit
    #: roundoff, the cap, and the number of states where the cap applied
    cond: float = 1.0
    nq: int = 0
    unit_roundoff: float = 0.0
    cap: float = 0.0
    capped: int = 0
    #: the functions held to their roundoff bound per state and output (the kernel
    #: table's ``error_bound``), with the largest such tolerance of the sample
    bounded: dict[str, float] = field(default_factory=dict)
    #: the functions of the table this build does not have, and why ("not in a float
    #: build"; the manifest's "left_out")
    left_out: dict[str, str] = field(default_factory=dict)

    def passed(self, name: str) -> bool:
        if name in self.margins:
            return self.margins[name] <= 1.0
        return self.errors[name] <= self.tolerance

    @property
    def ok(self) -> bool:
        return all(self.passed(name) for name in self.errors)

    def lines(self) -> list[str]:
        out = [r.line() for r in self.references]
        labels = list(self.by_reference) or ["reference"]
        table = self.by_reference or {"reference": self.errors}
        out.append(f"{'function':<30}" + "".join(f" {'vs ' + lb:>15}" for lb in labels)
                   + f"   (max rel. error; tolerance {self.tolerance:.0e}, {self.states} states)")
        for name in self.errors:
            cells = []
            for lb in labels:
                e = table[lb].get(name)
                if e is None:
                    cells.append(f" {'-':>15}")
                elif name in self.below_roundoff.get(lb, ()):
                    cells.append(f" {'below roundoff':>15}")
                else:
                    cells.append(f" {e:>15.3e}")
            mark = "*" if name in self.scaled else ("+" if name in self.bounded else "")
            out.append(f"{name + mark:<30}" + "".join(cells)
                       + f"   {'ok' if self.passed(name) else 'FAIL'}")
        for name, why in self.left_out.items():
            out.append(f"{name:<30} {why} (docs/control.md)")
        for name, top in self.bounded.items():
            out.append(f"+ {name}: held at each state, per output, to its first-order "
                       f"roundoff bound (docs/control.md), between {self.tolerance:.0e} and "
                       f"{self.cap:.0e}; up to {top:.2e} here; worst error / tolerance "
                       f"{self.margins.get(name, 0.0):.2f}")
        if self.scaled:
            worst = max(self.margins.get(name, 0.0) for name in self.scaled)
            capped = (f"; the cap applied at {self.capped} state(s)" if self.capped else "")
            out.append(f"* solves with M(q): held at each state to max({self.tolerance:.0e}, "
                       f"nq u cond(M)), at most {self.cap:.0e} (nq {self.nq}, u "
                       f"{self.unit_roundoff:.2e}); cond(M) up to {self.cond:.2e} here, so "
                       f"up to {max(self.scaled.values()):.2e}{capped}; worst error / "
                       f"tolerance {worst:.2f}")
        return out


def check_kernel(kernel: Any, desc: RobotDescription) -> None:
    """Raise :class:`UsageError` unless ``kernel`` has the joints of ``desc`` (count,
    names and order): comparing other joints would be meaningless."""
    names = tuple(kernel.joint_names)
    if kernel.nq == desc.nq and names == desc.joint_names:
        return
    where = getattr(kernel, "out_dir", "the kernel")
    raise UsageError(
        f"{where}: the kernel has {kernel.nq} joint(s) ({', '.join(names)}) but {desc.source} "
        f"has {desc.nq} ({', '.join(desc.joint_names)}): it was built from another "
        f"description; rebuild it from {desc.source} (ctcgen build {desc.source} -o {where}) "
        f"or verify it against its own description")


def _plan(desc: RobotDescription, policy: str) -> tuple[str, str]:
    """('full' | 'mg' | 'skip', why) for the SymPy reference under ``policy``."""
    n = desc.nq
    if policy not in REFERENCE_POLICIES:
        raise UsageError(f"unknown reference policy {policy!r}; use one of "
                         f"{', '.join(REFERENCE_POLICIES)}")
    if policy == "numeric":
        return "skip", "--reference numeric"
    if policy == "sympy":
        return ("full" if n <= SYMPY_FULL_MAX_NQ else "mg"), (
            "--reference sympy" + ("" if n <= SYMPY_MAX_NQ else
                                   f" (slow: {n} joints > {SYMPY_MAX_NQ}, minutes or more)"))
    if n <= SYMPY_FULL_MAX_NQ:
        return "full", f"{n} joint(s) <= {SYMPY_FULL_MAX_NQ}: cheap"
    if n <= SYMPY_MAX_NQ:
        return "mg", (f"{n} joints: cheap without the symbolic C (tens of seconds beyond "
                      f"{SYMPY_FULL_MAX_NQ} joints)")
    return "skip", (f"{n} joints > {SYMPY_MAX_NQ}: the SymPy derivation would take from "
                    f"10 s (5 joints) to hours (12); --reference sympy forces it")


def references(model: Dynamics | RobotDescription, policy: str = "auto",
               progress: Any = None) -> list[tuple[Any, ReferenceUsed]]:
    """The references ``verify`` compares with, each with its :class:`ReferenceUsed`:
    always the numeric one; the SymPy one when ``model`` is a :class:`Dynamics`, or
    per ``policy`` (see the module docstring). A skipped one has no model (None)."""
    from ..core.progress import Progress
    from ..model.dynamics import derive

    progress = progress or Progress(quiet=True)
    desc = model.desc if isinstance(model, Dynamics) else model
    out: list[tuple[Any, ReferenceUsed]] = []
    with progress.stage("reference", f"numeric Newton-Euler (numpy), {desc.nq} joints"):
        t0 = time.perf_counter()
        num = NumericReference(desc)
        num.mass_matrix(np.zeros((1, desc.nq)))  # fail here, not in the comparison
    out.append((num, ReferenceUsed("numeric", num.what, "always used",
                                   time.perf_counter() - t0)))
    if isinstance(model, Dynamics):
        t0 = time.perf_counter()
        ref = Reference(model)
        out.append((ref, ReferenceUsed("sympy", ref.what, "the model given",
                                       time.perf_counter() - t0)))
        return out
    kind, why = _plan(desc, policy)
    if kind == "skip":
        out.append((None, ReferenceUsed("sympy", "", why, None)))
        return out
    what = ("SymPy Lagrangian M, C, G" if kind == "full" else
            "SymPy Lagrangian M, G (C: exact Christoffel derivative of that M)")
    with progress.stage("reference", f"{what}, {desc.nq} joints"):
        t0 = time.perf_counter()
        ref = Reference(derive(desc, coriolis=kind == "full"))
    out.append((ref, ReferenceUsed("sympy", ref.what, why, time.perf_counter() - t0)))
    return out


def verify(kernel: Any, model: Dynamics | RobotDescription, n: int = 1000, seed: int = 0,
           reference: Reference | None = None, policy: str = "auto",
           progress: Any = None) -> VerifyReport:
    """Evaluate every compiled function against the references at ``n`` + edge states
    (of a build of some functions, ``build --functions``: those it has).

    Parameters
    ----------
    kernel : Kernel
        Must have the joints of ``model`` (else :class:`UsageError`).
    model : Dynamics or RobotDescription
        A :class:`Dynamics` is used as the SymPy reference (with the numeric one); from a
        description the SymPy reference is derived per ``policy``.
    reference : Reference, optional
        A SymPy reference already built from ``model`` (saves its set-up).
    policy : {"auto", "numeric", "sympy"}
        ``auto``: SymPy up to SYMPY_MAX_NQ joints; ``numeric``: the numeric one only;
        ``sympy``: both, whatever the size.
    progress : pipeline.Progress, optional
        Stage lines on stderr.
    """
    from ..core.progress import Progress

    progress = progress or Progress(quiet=True)
    desc = model.desc if isinstance(model, Dynamics) else model
    check_kernel(kernel, desc)
    if reference is not None:
        num = references(desc, "numeric", progress)[0]
        refs = [num, (reference, ReferenceUsed("sympy", reference.what, "the model given", 0.0))]
    else:
        refs = references(model, policy, progress)
    used = tuple(r for _, r in refs)
    refs = [(ref, r) for ref, r in refs if ref is not None]
    s = sample_states(desc, n, seed)
    if kernel.manifest["real"] == "float":
        # Compare arithmetic, not input quantisation: the reference sees the same
        # float32-rounded inputs as the kernel.
        s = {k: v.astype(np.float32).astype(float) for k, v in s.items()}
    q, qd, qdd = s["q"], s["qd"], s["qdd"]
    t_s = np.linspace(0.5, 2.0, desc.nq)
    if kernel.manifest["real"] == "float":
        t_s = t_s.astype(np.float32).astype(float)
    precision = kernel.manifest["real"]
    t0 = time.perf_counter()
    built = {f["name"] for f in kernel.manifest["functions"]}  # build --functions: some
    checked = [fn for fn in TABLE if fn.verify is not None and fn.name in built]
    rows = {fn.name for fn in TABLE if fn.verify is not None}  # a loop has no row to miss
    left_out = {f["name"]: f"not in a {precision} build" for f in
                kernel.manifest.get("left_out", ()) if f["name"] in rows}
    numeric = next(ref for ref, r in refs if r.label == "numeric")
    cond = condition_numbers(numeric.mass_matrix(q))
    per_state = tolerance_per_state(cond, desc.nq, precision)
    tolerance: dict[str, Any] = {fn.name: per_state if fn.solves_m and fn.verify == "states"
                                 else TOLERANCE[precision] for fn in checked}
    with progress.stage("compare", f"{q.shape[0]} states, {len(checked)} functions, "
                                   f"{len(refs)} reference(s)"):
        inputs: dict[str, Any] = {**s, "t_s": t_s}
        if "gains_from_settling_time" in built:  # every function with gains needs it
            g = kernel.gains_from_settling_time(t_s)
            inputs.update(g=g, kp=np.broadcast_to(g.kp, q.shape),
                          kv=np.broadcast_to(g.kv, q.shape))
        if "default_adaptive" in built:
            inputs.update(_adaptive_inputs(kernel, q.shape[0], seed))
        if "composite_update" in built:
            inputs.update(_composite_inputs(kernel, inputs, seed))
        if "kp" in inputs:  # the robust law's constants are drawn from the gains
            inputs["r"] = verify_robust(inputs, precision, refs[0][0].mass_matrix(q))
        inputs["sample"] = build_sample(kernel, desc)
        at = {fn.name: _states_of(fn, inputs, q.shape[0]) for fn in checked}
        got = {fn.name: _kernel_value(kernel, fn, at[fn.name]) for fn in checked}
        by_reference: dict[str, dict[str, float]] = {}
        below: dict[str, frozenset[str]] = {}
        margins: dict[str, float] = {}
        bounded: dict[str, float] = {}
        for ref, r in refs:
            atol = roundoff(ref, q, qd, np.concatenate([qdd, s["qdd_ref"]]))
            errs, flags = {}, set()
            for fn in checked:
                if fn.reference is None and not hasattr(ref, fn.name):
                    continue  # e.g. the SymPy reference has no regressor
                expected = _reference_value(ref, fn, at[fn.name])
                if expected is None:
                    continue  # the table's reference row has no value for this reference
                if fn.error_bound is not None and fn.name not in bounded:
                    # the bound at the first reference that has the function (numeric)
                    tolerance[fn.name] = bounded_tolerance(
                        np.asarray(fn.error_bound(ref, at[fn.name], expected)), expected,
                        precision)
                    bounded[fn.name] = max(float(np.max(t)) for t in tolerance[fn.name])
                errs[fn.name], flag, margin = _check(
                    got[fn.name], expected, atol.get(fn.name, 0.0), tolerance[fn.name])
                margins[fn.name] = max(margins.get(fn.name, 0.0), margin)
                if flag:
                    flags.add(fn.name)
            by_reference[r.label], below[r.label] = errs, frozenset(flags)
    worst = {name: max(errs[name] for errs in by_reference.values() if name in errs)
             for name in FUNCTIONS if name in got}
    scaled = {fn.name: float(np.max(per_state)) for fn in checked
              if fn.solves_m and fn.verify == "states"}
    return VerifyReport(worst, TOLERANCE[precision], q.shape[0], by_reference, below, used,
                        time.perf_counter() - t0, margins, scaled, float(np.max(cond)),
                        desc.nq, UNIT_ROUNDOFF[precision], TOLERANCE_CAP[precision],
                        int(np.sum(per_state >= TOLERANCE_CAP[precision])), bounded,
                        left_out)
