"""The plan: everything numeric a build's outputs need, computed once.

Between "derive the kernels" (:func:`ctcgen.pipeline.stages.derive_kernels`, a
:class:`~ctcgen.codegen.kernels.KernelSet`) and "render the files"
(:mod:`ctcgen.codegen.emit`) stands one frozen :class:`Plan`: the tree and its blocks,
the sizes, pi's layout and the base parameters, the settling constant, the robust law's
constants, the adaptive law's defaults, the control-rate report and (``--params
runtime``) the parameter struct. Every analysis evaluates the model at the states of
one :class:`Sample`, drawn once per plan (:func:`draw`) from one box
(:func:`ctcgen.model.parameters.sampling_box`), and recorded in the manifest
("sample") so that ``verify`` evaluates its references at the build's states instead of
drawing its own. :meth:`Plan.to_manifest` serialises the plan; rendering only loops and
prints it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control import rates as _rates
from ..control import robust as _robust
from ..control.adaptive import ADAPTATION, LEAKAGE, Adaptive, Scaling, scaling, settings
from ..control.gains import Robust, round_up
from ..core.errors import CodegenError
from ..core.settling import settling_constant
from ..description.robot import RobotDescription, c_name
from ..description.validation import INERTIA_TOLERANCE
from ..model.parameters import SEED, STATES, Layout, Parameters, sample_states, sampling_box
from .functions import BY_NAME, SIZES, TABLE
from .kernels import KernelSet, expression_names, missing

#: The firmware example's controller rate (CONTROL_RATE_HZ of firmware/example.c.j2) [Hz].
FIRMWARE_RATE_HZ = 1000.0

#: NAME_params_add_payload refuses a payload inertia whose "second moment" matrix
#: (tr I / 2) 1 - I (PSD exactly when I is PSD and meets the triangle inequalities) has
#: an eigenvalue below -(PAYLOAD_TOLERANCE[real] * sum |I_ij| + INERTIA_TOLERANCE): at
#: least as wide as the description's test, which Kernel.add_payload applies first, plus
#: the rounding of the inputs to the real type.
PAYLOAD_TOLERANCE = {"double": 1e-12, "float": 1e-5}


def c_literal(x: float, real: str) -> str:
    """A float as a C literal that round-trips (``f``-suffixed for float)."""
    text = repr(float(x))
    if "e" not in text and "." not in text and "inf" not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


def from_literal(text: str) -> float:
    """The float a :func:`c_literal` (or ``INFINITY``, ``-INFINITY``) was written from."""
    if text.lstrip("-") == "INFINITY":
        return -np.inf if text.startswith("-") else np.inf
    return float(text.removesuffix("f"))


# --------------------------------------------------------------------------- the sample


@dataclass(frozen=True, eq=False)
class Sample:
    """The states a plan's analyses evaluate the model at, all drawn from one box.

    ``lower``, ``upper`` (nq,): the box of q (:func:`~ctcgen.model.parameters.sampling_box`:
    the joint limits, else +-pi rad or +-0.5 m). ``q``, ``qd``, ``qdd`` (STATES, nq): the
    states of the base map and of the adaptive law's scaling (seed ``seed``, the base
    map's). ``robust``: the robust bound's configurations, qd directions and plants
    (:func:`ctcgen.control.robust.samples`). ``configurations`` (n + 4, nq): the
    control-rate report's (:func:`ctcgen.control.rates.joint_samples`). Each analysis keeps
    its own count and seed (so that a build's numbers are those of the analyses alone),
    but none draws on its own.
    """

    lower: np.ndarray
    upper: np.ndarray
    seed: int
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    robust: _robust.Samples
    configurations: np.ndarray
    rates_seed: int

    def manifest(self) -> dict[str, Any]:
        """The manifest's "sample": the box, and each analysis' count and seed."""
        return {"lower": self.lower.tolist(), "upper": self.upper.tolist(),
                "states": int(self.q.shape[0]), "seed": self.seed,
                "robust": {"configurations": int(self.robust.q.shape[0]),
                           "directions": int(self.robust.directions.shape[1]),
                           "plants": int(self.robust.s.shape[0]), "seed": _robust.SEED},
                "rates": {"configurations": int(self.configurations.shape[0]),
                          "seed": self.rates_seed}}

    @classmethod
    def from_manifest(cls, entry: dict[str, Any], desc: RobotDescription) -> Sample:
        """The sample a manifest's "sample" records, drawn again (the plants of the robust
        bound from ``desc``'s uncertainty, as the build did)."""
        if entry["robust"]["seed"] != _robust.SEED:
            raise CodegenError(f"the build's robust samples were drawn with seed "
                               f"{entry['robust']['seed']}, this ctcgen's with "
                               f"{_robust.SEED}; rebuild")
        sample = draw(desc, (np.array(entry["lower"], dtype=float),
                             np.array(entry["upper"], dtype=float)),
                      states=entry["states"], seed=entry["seed"],
                      rates=entry["rates"]["configurations"] - 4,
                      rates_seed=entry["rates"]["seed"])
        if sample.manifest() != entry:
            raise CodegenError(f"the build's sample {entry} is not what this ctcgen draws "
                               f"for {desc.name} ({sample.manifest()}); rebuild")
        return sample


def draw(desc: RobotDescription, box: tuple[np.ndarray, np.ndarray] | None = None, *,
         states: int = STATES, seed: int = SEED, rates: int = _rates.SAMPLES,
         rates_seed: int = 0) -> Sample:
    """The :class:`Sample` of ``desc`` (``box``: (lower, upper) of q, default
    :func:`~ctcgen.model.parameters.sampling_box` of its joints)."""
    lower, upper = sampling_box(desc.actuated) if box is None else box
    revolute = np.array([j.type == "revolute" for j in desc.actuated], dtype=bool)
    q, qd, qdd = sample_states(lower, upper, revolute, states, seed)
    return Sample(lower, upper, seed, q, qd, qdd,
                  _robust.samples(desc, _robust.groups(desc), (lower, upper)),
                  _rates.joint_samples(_rates.joint_specs(desc), rates, rates_seed,
                                       (lower, upper)), rates_seed)


# --------------------------------------------------------------------------- the analyses


def sizes(desc: RobotDescription, kernels: KernelSet,
          functions: tuple[str, ...] | None = None) -> dict[str, int]:
    """The value of every size of :data:`ctcgen.codegen.functions.SIZES`: nq from the description,
    the others from the CasADi outputs that have them (the second of two dims). A build
    of some ``functions`` only has the sizes of their outputs, and np and nb where it has
    pi (``--params runtime``: its struct has np fields)."""
    found = {"nq": desc.nq}
    for spec in TABLE:
        if spec.expression is None or (functions is not None and spec.name not in functions):
            continue
        f = kernels.functions[spec.expression.name]
        for i, a in enumerate(spec.outputs if spec.body == "casadi" else ()):
            for k, d in enumerate(a.dims):
                n = f.size1_out(i) if k == len(a.dims) - 1 else f.size2_out(i)  # transposed
                if found.setdefault(d, n) != n:
                    raise CodegenError(f"{spec.name}: {a.name} has {n} for size {d}, "
                                       f"elsewhere {found[d]}")
    pars = kernels.parameters
    if functions is not None and pars is not None:
        found.setdefault("np", len(pars.names))
        found.setdefault("nb", pars.base.nb)
    lacking = set(SIZES) - set(found)
    if lacking and functions is None:
        raise CodegenError(f"sizes {sorted(lacking)} are not the size of any output")
    return found


def tree(desc: RobotDescription) -> dict[str, Any]:
    """The manifest's "tree": each actuated joint's nearest actuated ancestor ("parents",
    -1 for the base; fixed joints merged) and whether the tree branches (a chain has
    parents[i] == i - 1 for every joint). A branching tree's mass matrix is factorised
    without fill-in (Featherstone's LTL, templates/c/_solve_spd.c.j2)."""
    from ..model.recursive import merged_bodies

    parents = [b.parent for b in merged_bodies(desc)]
    return {"parents": parents,
            "branched": any(p != i - 1 for i, p in enumerate(parents)),
            "blocks": (b := blocks(parents)),
            "subtrees": 1 if b is None else len({tuple(x) for x in b})}


def blocks(parents: list[int]) -> list[list[int]] | None:
    """Where the joints hang from the base in more than one subtree (a hand's fingers,
    a dual-arm torso's arms and head), M and M^-1 are block diagonal, one block per
    subtree: per joint, the [first, end) range of its subtree's indices (contiguous, the
    joints being in depth-first order); None for a single subtree. The forward-dynamics
    derivatives' solves skip the columns outside a row's block, which stay 0."""
    root: list[int] = []
    for i, p in enumerate(parents):
        root.append(i if p < 0 else root[p])
    if len(set(root)) < 2:
        return None
    span = {r: [root.index(r), len(root) - root[::-1].index(r)] for r in set(root)}
    if any(root[i] != r for r, (a, b) in span.items() for i in range(a, b)):
        return None  # not contiguous (not depth-first order): no blocks
    return [span[r] for r in root]


@dataclass(frozen=True)
class RobustPlan:
    """The robust law's constants of a build (``NAME_ROBUST_DEFAULT``): the sampled bound
    (rounded, None without an uncertainty), the constants designed from it, and the
    range of M's eigenvalues over the sampled configurations."""

    bounds: _robust.Bounds | None
    constants: Robust
    mass_range: tuple[float, float]


def robust_plan(desc: RobotDescription, kernels: KernelSet, sample: Sample) -> RobustPlan:
    """The robust law's constants, sampled from the description's uncertainty with the
    generated regressor (:mod:`ctcgen.control.robust`) at ``sample.robust``."""
    pi = kernels.parameters.values if kernels.runtime and kernels.parameters else None
    regressor = kernels.functions["regressor"]
    bounds = _robust.kernel_bounds(desc, regressor, pi, sample.robust)
    if bounds is not None:  # the same bits on every host (see control.round_up)
        bounds = bounds.rounded()
        mass = (bounds.mass_min, bounds.mass_max)
    else:  # the ultimate bound needs M's range, with any constants
        M0, _, _ = _robust.kernel_mass_matrices(desc, regressor, pi, sample.robust.q)
        lo, hi = (round_up(x) for x in _robust.mass_range(M0))  # as Bounds.rounded
        mass = (lo, hi)
    return RobustPlan(bounds, _robust.design(desc, bounds), mass)


def robust_origin(desc: RobotDescription, plan: RobustPlan, sample: Sample) -> str:
    """What the robust constants were computed from, in words (the manifest's
    "robust" / "origin")."""
    if plan.bounds is None:
        return ("the description states no uncertainty: rho = 0, so robust_torque is "
                "computed_torque")
    u = desc.uncertainty
    assert u is not None
    box = _robust.groups(desc)
    stated = [f"{g.name} {'0 to 1 x its mass' if g.lo == 0 else f'+-{g.hi:g}'}"
              if not g.name.startswith("joint") else g.name + " friction" for g in box]
    return (f"sampled (not proven) from the description's uncertainty ({'; '.join(stated)})"
            f": the largest ||M^-1 dM|| and |M^-1 dh| terms (norms of the metric of M) over "
            f"{sample.robust.q.shape[0]} configurations within the joint limits, "
            f"{sample.robust.directions.shape[1]} directions of qd each and "
            f"{sample.robust.s.shape[0]} plants of the uncertainty box; epsilon "
            + ("from the description" if u.boundary_layer is not None else
               f"for {_robust.DESIGN_RATE_HZ:g} Hz control"))


def robust_manifest(desc: RobotDescription, plan: RobustPlan, sample: Sample,
                    real: str) -> dict[str, Any]:
    """The manifest's "robust": the constants (also as C literals), whether they come from
    an uncertainty, from what, and M's eigenvalue range."""
    r = plan.constants
    values = {f: getattr(r, f) for f in r.FIELDS}
    return {**values, "uncertain": plan.bounds is not None,
            "origin": robust_origin(desc, plan, sample), "mass_range": list(plan.mass_range),
            "literals": [c_literal(values[f], real) for f in r.FIELDS]}


@dataclass(frozen=True, eq=False)
class AdaptivePlan:
    """The adaptive law's :class:`~ctcgen.control.adaptive.Scaling` of the model and its
    default settings for the description's settling times."""

    scaling: Scaling
    default: Adaptive


def adaptive_plan(desc: RobotDescription, kernels: KernelSet, sample: Sample) -> AdaptivePlan:
    """The :class:`AdaptivePlan` from M and the Slotine-Li base regressor of the kernels at
    ``sample``'s states (qd_r = qd, qdd_r = qdd)."""
    pars = kernels.parameters
    if pars is None:
        raise CodegenError("the kernel set has no parameters pi (no regressor)")
    M = np.array([np.array(kernels.evaluate("mass_matrix", *x)) for x in zip(sample.q)])
    Yb = np.array([np.array(kernels.evaluate("base_regressor_sl", *x)).T
                   for x in zip(sample.q, sample.qd, sample.qd, sample.qdd)])
    # the same bits on every host: M and Y_b from the kernels (CasADi's scalar code,
    # libm's cos and sin), then elementwise products, einsum without BLAS and means
    s = scaling(pars.base, M, Yb)
    return AdaptivePlan(s, settings(s, desc.controller.settling_time,
                                    desc.controller.threshold,
                                    nominal=pars.base.to_base(pars.values)))


def adaptive_manifest(plan: AdaptivePlan, real: str) -> dict[str, Any]:
    """The manifest's "adaptive": the scaling, the factors, and the default settings as C
    literals (an infinite bound as -INFINITY / INFINITY, from <math.h>)."""
    a = plan.default

    def literals(x: np.ndarray) -> list[str]:
        return [c_literal(v, real) if np.isfinite(v) else ("INFINITY" if v > 0 else "-INFINITY")
                for v in x]

    return {**plan.scaling.manifest(), "adaptation": ADAPTATION, "leakage": LEAKAGE,
            "default": {k: literals(getattr(a, k)) for k in ADAPTIVE_FIELDS}}


#: The fields of :class:`~ctcgen.control.adaptive.Adaptive` the manifest's "adaptive" /
#: "default" holds, in the order of ``NAME_adaptive_t``.
ADAPTIVE_FIELDS = ("lam", "kd", "gamma", "lower", "upper", "leak")


def rate_report(desc: RobotDescription, kernels: KernelSet, sample: Sample) -> _rates.RateReport:
    """The per-joint sampled-loop report at :data:`FIRMWARE_RATE_HZ`
    (:mod:`ctcgen.control.rates`) at ``sample.configurations``."""
    return _rates.rate_report(
        _rates.damping(desc, _rates.kernelset_mass_matrix(kernels), sample.configurations),
        desc.controller.settling_time, desc.controller.threshold, FIRMWARE_RATE_HZ)


def rate_manifest(report: _rates.RateReport) -> dict[str, Any]:
    """The manifest's "control_rate".

    Its figures come from LAPACK (M^-1, eigenvalues), which differ from CPU to CPU in
    the last digits; the report holds them as text to 3 or 4 significant digits (a
    canonical rounding: two hosts write other text only where a figure lies within
    1e-15 of a rounding point, a chance of about 1e-12), never as full doubles."""
    def g(x: float | None) -> str:
        return "-" if x is None else f"{x:.4g}"

    return {"rate_hz": f"{report.rate_hz:g}", "ok": report.ok, "warnings": report.warnings(),
            "joints": [{"name": j.name, "b_over_m": f"{j.rate:.3g}", "bT_m": f"{j.bT_m:.3g}",
                        "w0T": f"{j.w0T:.3g}", "stable": j.stable, "t_s": f"{j.t_s:g}",
                        "t_s_sampled": g(j.t_s_sampled),
                        "drift": "-" if j.drift is None else f"{100 * j.drift:+.1f} %"}
                       for j in report.joints]}


def runtime_params(desc: RobotDescription, pars: Parameters | None,
                   real: str) -> dict[str, Any]:
    """The manifest's "runtime_params" (``--params runtime`` only): the fields of
    ``NAME_params_t`` (one per entry of pi, in pi's order, C identifiers of pi's names;
    "heading": the comment that opens a body's or a joint's fields, else None), and the
    bodies that ``NAME_params_add_payload`` indexes."""
    if pars is None:
        raise CodegenError("--params runtime: the kernel set has no parameters pi")
    fields = [c_name(n) for n in pars.names]
    twice = sorted({f for f in fields if fields.count(f) > 1})
    if twice:
        raise CodegenError(f"--params runtime: the parameters {', '.join(twice)} have the same "
                           "C name (link or joint names that differ only in characters C "
                           "identifiers cannot hold); rename one of the links or joints")
    layout, links = pars.layout, pars.links
    heading: dict[int, str] = {layout.body(i).start: f"{i}: body {c_name(lk)}"
                               for i, lk in enumerate(links)}
    heading.update({layout.joint(j.index).start: f"joint {c_name(j.name)}"
                    for j in desc.actuated})
    return {"struct": f"{desc.name}_params_t", "np": len(fields),
            "fields": [{"name": n, "c_name": f, "default": c_literal(x, real),
                        "heading": heading.get(k)}
                       for k, (n, f, x) in enumerate(zip(pars.names, fields, pars.values,
                                                         strict=True))],
            "bodies": [{"index": i, "link": lk, "c_link": c_name(lk)}
                       for i, lk in enumerate(links)],
            "body_list": ", ".join(f"{i} {c_name(lk)}" for i, lk in enumerate(links)),
            # NAME_params_add_payload's test of the payload's inertia (see there)
            "inertia_tolerance": c_literal(PAYLOAD_TOLERANCE[real], real),
            "inertia_floor": c_literal(INERTIA_TOLERANCE, real)}


# --------------------------------------------------------------------------- the plan


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything numeric the outputs of one build need (see the module docstring)."""

    desc: RobotDescription
    real: str
    runtime: bool
    sample: Sample
    tree: dict[str, Any]
    sizes: dict[str, int]
    parameters: Parameters | None  # None: a build of no regressor (--functions)
    P: float
    robust: RobustPlan | None  # None: a build without robust_default (--functions)
    adaptive: AdaptivePlan | None  # None: a build without default_adaptive
    rates: _rates.RateReport

    @property
    def layout(self) -> Layout:
        """pi's :class:`~ctcgen.model.parameters.Layout`."""
        if self.parameters is None:
            raise CodegenError("this build has no parameters pi (no regressor was built)")
        return self.parameters.layout

    def literal(self, x: float) -> str:
        """``x`` as a C literal of the plan's real type."""
        return c_literal(x, self.real)

    def to_manifest(self) -> dict[str, Any]:
        """The plan as the manifest's entries: "sample", "tree", "robust", "adaptive",
        "control_rate", "parameters" (with "layout") and, for ``--params runtime``,
        "runtime_params"; "robust", "adaptive" and "parameters" are None in a build
        (``--functions``) that has no use for them."""
        return {
            **({"runtime_params": runtime_params(self.desc, self.parameters, self.real)}
               if self.runtime else {}),
            "sample": self.sample.manifest(),
            "tree": self.tree,
            "robust": None if self.robust is None else
            robust_manifest(self.desc, self.robust, self.sample, self.real),
            "control_rate": rate_manifest(self.rates),
            "adaptive": None if self.adaptive is None else
            adaptive_manifest(self.adaptive, self.real),
            # pi of the regressors and the base parameters (ctcgen.model.parameters)
            "parameters": None if self.parameters is None else
            self.parameters.manifest(self.literal),
        }


def make_plan(desc: RobotDescription, kernels: KernelSet, real: str,
              sample: Sample | None = None,
              functions: tuple[str, ...] | None = None) -> Plan:
    """The :class:`Plan` of ``kernels`` (derived from ``desc``) in the real type ``real``,
    every analysis at ``sample`` (default :func:`draw` of ``desc``, drawn once here).
    ``functions``: the functions the build makes (a
    :func:`~ctcgen.codegen.functions.selection`; None: all); the robust constants and the
    adaptive defaults are planned only for a build of robust_default and
    default_adaptive, pi only where the kernels have it (a regressor, or ``--params
    runtime``)."""
    built = set(BY_NAME) if functions is None else set(functions)
    lacking = missing(kernels, expression_names(functions))
    if lacking:  # e.g. lagrangian_kernels alone: no regressors (pipeline.derive_kernels)
        raise CodegenError(f"the kernel set ({kernels.formulation}) lacks "
                           f"{', '.join(sorted(lacking))}; add a formulation that provides it")
    if kernels.parameters is None and (functions is None or kernels.runtime):
        raise CodegenError("the kernel set has no parameters pi (no regressor)")
    sample = draw(desc) if sample is None else sample
    return Plan(desc, real, kernels.runtime, sample, tree(desc),
                sizes(desc, kernels, functions), kernels.parameters,
                settling_constant(desc.controller.threshold),
                robust_plan(desc, kernels, sample) if "robust_default" in built else None,
                adaptive_plan(desc, kernels, sample) if "default_adaptive" in built else None,
                rate_report(desc, kernels, sample))
