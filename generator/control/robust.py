"""The bound of the robust computed-torque law, sampled from the description's
``uncertainty:`` at build time (docs/control.md, "The robust law").

With the plant M q'' + h = u and the law u = M^ v + h^ of the model (M^, h^), the
plant's acceleration is q'' = v + eta with

    eta = (M^-1 M^ - I) v + M^-1 (h^ - h) = -M^-1 dM v - M^-1 dh,   dM = M - M^, dh = h - h^

(M, h the plant's). The robust law (:func:`ctcgen.control.gains.robust_auxiliary`) needs
|eta| <= rho in the norm weighted by the model's mass matrix, |x| = |x|_M^ =
sqrt(x^T M^ x) (the law's dv is -rho M^-1 w / |w|_M^-1, the dual of that norm); Spong's
condition is then ||M^-1 dM|| <= alpha < 1 in the norm that |.|_M^ induces,

    ||M^-1 dM||_M^ = ||L^T M^-1 dM L^-T||_2   (M^ = L L^T)

which is the largest |lambda| of the eigenvalues of M^-1 dM (L^T M^-1 dM L^-T =
(I + D)^-1 D with D = L^-1 dM L^-T symmetric): invariant to the joints' units and scales,
r / (1 - r) when every link's mass may be r too light. With |M^-1 dh|_M^ <= phi0 +
phi1 |qd|_M^ + phi2 |qd|_M^^2 the law covers eta for

    rho = (alpha |a|_M^ + phi0 + phi1 |qd|_M^ + phi2 |qd|_M^^2) / (1 - alpha)

(|eta| <= alpha |v| + |M^-1 dh| and |v| <= |a| + rho). dh splits by how it grows with
qd: gravity dG(q) and Coulomb friction (phi0), viscous friction (phi1) and the Coriolis
and centrifugal efforts dC(q, qd) qd, homogeneous of degree 2 in qd (phi2): so the
bound holds at any speed and no velocity range is baked in.

**How the constants are computed (a sampled bound, not a proof).** Every plant the
uncertainty allows is the model with each uncertain quantity s_g in its interval: a
link's mass and inertia times 1 + s_g, s_g in [-r, r]; a payload of s_g times its mass,
s_g in [0, 1]; a joint's viscous and Coulomb friction plus s_g times their bounds, s_g
in [-1, 1]. M and h are linear in the dynamic parameters pi, so dM and the inertial dh
are the generated regressor's columns (the CasADi Function the C is generated from) times
dpi = sum_g s_g dpi_g: every plant of the box is exact from one regressor, without a
kernel per plant. The maxima of ||M^-1 dM||_M^, |M^-1 (dG + dc sign qd)|_M^,
|M^-1 db qd|_M^ and |M^-1 dC(q, qd) qd|_M^ at |qd|_M^ = 1 are taken over

- :data:`CONFIGURATIONS` random configurations within the joint limits (+-pi rad or
  +-0.5 m for a joint without limits) and four more: zero, the lower and upper limits
  and their middle;
- :data:`DIRECTIONS` random directions of qd per configuration, uniform on the sphere
  |qd|_M^ = 1 (qd = L^-T n, n uniform on the unit sphere: the samples, too, do not depend
  on the joints' scales);
- every vertex of the box of s (at most :data:`VERTICES`; beyond, that many random
  vertices, the two extreme ones included) and :data:`INTERIOR` random points inside it,

all drawn with the fixed seed :data:`SEED`, so a build is reproducible.
:func:`reference_bounds` computes the same maxima at the same samples from the numpy
Newton-Euler model of each plant's own description (``ctcgen verify`` compares the two).
A sample can miss the worst case: the bound is a sampled estimate of the supremum, not a
proven bound.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import DescriptionError, Problem
from ..description.robot import Joint, Link, RobotDescription
from ..model.parameters import Layout, sampling_box
from .gains import Robust, round_up

CONFIGURATIONS = 128
DIRECTIONS = 4
VERTICES = 64
INTERIOR = 16
SEED = 20261215
#: The rate the default boundary layer is sized for (the firmware example's) [Hz].
DESIGN_RATE_HZ = 1000.0


@dataclass(frozen=True)
class Group:
    """One uncertain quantity of the plant: s in [lo, hi] adds s ``dpi`` to pi's body
    parameters (10 nq) and s ``viscous``, s ``coulomb`` (nq each) to the joints' friction."""

    name: str
    lo: float
    hi: float
    dpi: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray


def body_parameters(desc: RobotDescription) -> np.ndarray:
    """The body part of pi (10 nq: m, m c, I about the body origin, per moving body)."""
    from ..model.recursive import dynamic_parameters, merged_bodies

    return np.concatenate([dynamic_parameters(b) for b in merged_bodies(desc)])


def scaled_link(desc: RobotDescription, link: str, factor: float) -> RobotDescription:
    """``desc`` with ``link``'s mass and inertia times ``factor``."""
    def scale(lk: Link) -> Link:
        if lk.name != link:
            return lk
        return dataclasses.replace(lk, mass=lk.mass * factor,
                                   inertia=tuple(x * factor for x in lk.inertia))  # type: ignore[arg-type]
    return dataclasses.replace(desc, links=tuple(scale(lk) for lk in desc.links))


PAYLOAD = "\0payload"  # a link name no description can have


def with_payload(desc: RobotDescription, share: float) -> RobotDescription:
    """``desc`` with ``share`` (0..1) of its uncertainty's payload on the payload's link: a
    link fixed to it at the payload's centre of mass."""
    assert desc.uncertainty is not None and desc.uncertainty.payload is not None
    p = desc.uncertainty.payload
    link = Link(PAYLOAD, p.mass * share, (0.0, 0.0, 0.0),
                tuple(x * share for x in p.inertia))  # type: ignore[arg-type]
    joint = Joint(PAYLOAD, "fixed", p.link, PAYLOAD, p.com, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                  0.0, 0.0, 0.0, math.inf, -math.inf, math.inf, math.inf, -1)
    return dataclasses.replace(desc, links=(*desc.links, link), joints=(*desc.joints, joint))


def groups(desc: RobotDescription) -> list[Group]:
    """The uncertain quantities of ``desc.uncertainty``, in the order links, payload,
    joints (empty without an uncertainty)."""
    u = desc.uncertainty
    if u is None:
        return []
    nq = desc.nq
    base = body_parameters(desc)
    zero = np.zeros(nq)
    out = [Group(f"link {lu.link}", -lu.relative, lu.relative,
                 body_parameters(scaled_link(desc, lu.link, 2.0)) - base, zero, zero)
           for lu in u.links if lu.relative > 0]
    if u.payload is not None:
        out.append(Group(f"payload on {u.payload.link}", 0.0, 1.0,
                         body_parameters(with_payload(desc, 1.0)) - base, zero, zero))
    index = {j.name: j.index for j in desc.actuated}
    for ju in u.joints:
        if ju.viscous == 0 and ju.coulomb == 0:
            continue
        b, c = zero.copy(), zero.copy()
        b[index[ju.joint]], c[index[ju.joint]] = ju.viscous, ju.coulomb
        out.append(Group(f"joint {ju.joint}", -1.0, 1.0, np.zeros_like(base), b, c))
    return out


@dataclass(frozen=True)
class Samples:
    """Where the bound is sampled: configurations q (S, nq), unit vectors n (S, D, nq)
    that give the directions of qd (:func:`weighted_directions`), and points s of the
    uncertainty box (K, G)."""

    q: np.ndarray
    directions: np.ndarray
    s: np.ndarray


def samples(desc: RobotDescription, box: list[Group],
            limits: tuple[np.ndarray, np.ndarray] | None = None) -> Samples:
    """The fixed samples of the bound (see the module's docstring); ``limits``: the
    (lo, hi) box of q (default :func:`ctcgen.model.parameters.sampling_box` of the
    joints; a build's plan passes the box it recorded)."""
    rng = np.random.default_rng(SEED)
    nq = desc.nq
    lo, hi = sampling_box(desc.actuated) if limits is None else limits
    q = np.vstack([rng.uniform(lo, hi, (CONFIGURATIONS, nq)),
                   np.clip(np.zeros(nq), lo, hi), lo, hi, (lo + hi) / 2])
    d = rng.standard_normal((q.shape[0], DIRECTIONS, nq))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    g = len(box)
    low = np.array([b.lo for b in box])
    high = np.array([b.hi for b in box])
    if g <= math.log2(VERTICES):
        bits = (np.arange(2 ** g)[:, None] >> np.arange(g)[None, :]) & 1
    else:
        bits = np.vstack([np.zeros(g, dtype=int), np.ones(g, dtype=int),
                          rng.integers(0, 2, (VERTICES - 2, g))])
    vertices = np.where(bits == 1, high, low)
    interior = low + (high - low) * rng.uniform(0.0, 1.0, (INTERIOR, g))
    return Samples(q, d, np.vstack([vertices, interior]) if g else np.zeros((0, 0)))


@dataclass(frozen=True)
class Bounds:
    """The sampled bound: alpha (sup ||M^-1 dM||_M^) and phi0, phi1, phi2 (of
    |M^-1 dh|_M^); ``mass_min``, ``mass_max`` the smallest and largest eigenvalue of the
    model's M^ over the sampled configurations [kg m^2 or kg] (the default boundary layer
    and the ultimate bound need them)."""

    alpha: float
    phi0: float
    phi1: float
    phi2: float
    mass_min: float = 1.0
    mass_max: float = 1.0

    def as_tuple(self) -> tuple[float, float, float, float]:
        return self.alpha, self.phi0, self.phi1, self.phi2

    def rounded(self) -> Bounds:
        """Every field rounded up by :func:`ctcgen.control.gains.round_up`: the canonical
        values a build writes, the same bits on every host."""
        return Bounds(*(round_up(getattr(self, f.name)) for f in dataclasses.fields(self)))


def weighted_directions(M0: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The directions of qd at each configuration: d = L^-T n with M0 = L L^T, so that
    |d|_M0 = |n| = 1. M0 (S, nq, nq) the model's mass matrices, n (S, D, nq)."""
    L = np.linalg.cholesky(M0)
    d: np.ndarray = np.linalg.solve(np.swapaxes(L, -2, -1)[:, None], n[..., None])[..., 0]
    return d


def mass_range(M0: np.ndarray) -> tuple[float, float]:
    """The smallest and largest eigenvalue of the mass matrices M0 (S, nq, nq)."""
    eig = np.linalg.eigvalsh(M0)
    return float(np.min(eig)), float(np.max(eig))


def _maxima(M0: np.ndarray, dM: np.ndarray, dG: np.ndarray, dc: np.ndarray,
            db: np.ndarray, dcoul: np.ndarray, directions: np.ndarray) -> Bounds:
    """The maxima over every (configuration, point of the box, direction) of the plant
    M = M0 + dM, in the norm |x|_M0 = |L^T x| (M0 = L L^T, the model's): M0 (S, nq, nq);
    dM (K, S, nq, nq), dG (K, S, nq), dc (K, S, D, nq) the Coriolis and centrifugal
    change at the directions, db, dcoul (K, nq) the friction change; directions
    (S, D, nq), of |d|_M0 = 1 (:func:`weighted_directions`)."""
    M = M0[None] + dM
    Minv = np.linalg.inv(M)
    LT = np.swapaxes(np.linalg.cholesky(M0), -2, -1)  # (S, nq, nq): |x|_M0 = |L^T x|
    # ||M^-1 dM||_M0 = ||L^T M^-1 dM L^-T||_2
    E = LT[None] @ np.linalg.solve(np.swapaxes(LT, -2, -1)[None],
                                   np.swapaxes(Minv @ dM, -2, -1)).swapaxes(-2, -1)
    alpha = float(np.max(np.linalg.norm(E, ord=2, axis=(-2, -1)), initial=0.0))

    def largest(x: np.ndarray) -> float:  # max |M^-1 x|_M0 over (K, S, D) of x (K, S, D, nq)
        y = np.einsum("ksij,ksdj->ksdi", Minv, x)
        return float(np.max(np.linalg.norm(np.einsum("sij,ksdj->ksdi", LT, y), axis=-1),
                            initial=0.0))

    sign = np.sign(directions)  # (S, D, nq)
    phi0 = largest(dG[:, :, None, :] + dcoul[:, None, None, :] * sign[None])
    phi1 = largest(db[:, None, None, :] * directions[None])
    phi2 = largest(dc)
    return Bounds(alpha, phi0, phi1, phi2, *mass_range(M0))


def regressor_batch(regressor: Any, runtime_pi: np.ndarray | None, q: np.ndarray,
                    qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """The regressor's CasADi Function (as :func:`ctcgen.codegen.kernels.make_kernels` built it:
    Y transposed, maybe with pi first and [cos q; sin q] last) at N states: (N, nq, np)."""
    from ..model.formulation import evaluate_states, trig_input

    n = q.shape[0]
    # cos and sin as before this evaluation went state by state (numpy's, on q.T: its
    # SIMD code may depend on the layout), so the plan's numbers stay the same bits
    values = {"q": q, "qd": qd, "qdd": qdd,
              "trig": np.vstack([np.cos(q.T), np.sin(q.T)]).T}
    if runtime_pi is not None:
        values["p"] = np.tile(runtime_pi[None, :], (n, 1))
    names = regressor.name_in()
    assert trig_input(regressor) is None or "trig" in names
    return evaluate_states(regressor, [values[name] for name in names])



def kernel_mass_matrices(desc: RobotDescription, regressor: Any,
                         runtime_pi: np.ndarray | None, q: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model's M^ at the configurations q (S, nq) from the generated regressor
    (M's column k is (Y(q, 0, e_k) - Y(q, 0, 0)) pi, plus the armature), with the
    regressor's body columns: (M0 (S, nq, nq), Y0 (S, nq, 10 nq) at rest,
    cols (S, k, nq, 10 nq) of M's columns)."""
    S, nq = q.shape
    zero = np.zeros((S, nq))
    q_all = np.vstack([q, np.repeat(q, nq, axis=0)])
    qd_all = np.zeros((S + S * nq, nq))
    qdd_all = np.vstack([zero, np.tile(np.eye(nq), (S, 1))])
    Y = regressor_batch(regressor, runtime_pi, q_all, qd_all, qdd_all)[:, :, :Layout(nq).n_body]
    Y0 = Y[:S]  # (S, nq, np): gravity
    cols = Y[S:].reshape(S, nq, nq, -1) - Y0[:, None]  # (S, k, nq, np)
    M0 = np.einsum("skip,p->sik", cols, body_parameters(desc))  # rows i, columns k
    return M0 + np.diag([j.armature for j in desc.actuated]), Y0, cols


def kernel_bounds(desc: RobotDescription, regressor: Any,
                  runtime_pi: np.ndarray | None = None,
                  sm: Samples | None = None) -> Bounds | None:
    """The sampled bound from the generated regressor (``regressor``: its CasADi Function;
    ``runtime_pi``: pi for a ``--params runtime`` one, whose first input is p) at the
    samples ``sm`` (default :func:`samples`). None without an uncertainty."""
    box = groups(desc)
    if not box:
        return None
    nq = desc.nq
    sm = samples(desc, box) if sm is None else sm
    S, D = sm.q.shape[0], DIRECTIONS
    M0, Y0, cols = kernel_mass_matrices(desc, regressor, runtime_pi, sm.q)
    directions = weighted_directions(M0, sm.directions)
    # (Y(q, d, 0) - Y0) pi = C(q, d) d at the directions d
    Yc = regressor_batch(regressor, runtime_pi, np.repeat(sm.q, D, axis=0),
                         directions.reshape(S * D, nq),
                         np.zeros((S * D, nq)))[:, :, :Layout(nq).n_body].reshape(S, D, nq, -1)
    dpi = np.array([b.dpi for b in box])  # (G, 10 nq)
    s = sm.s  # (K, G)
    dpis = s @ dpi  # (K, 10 nq)
    dM = np.einsum("skip,cp->csik", cols, dpis)
    dG = np.einsum("sip,cp->csi", Y0, dpis)
    dc = np.einsum("sdip,cp->csdi", Yc - Y0[:, None], dpis)
    db = s @ np.array([b.viscous for b in box])
    dcoul = s @ np.array([b.coulomb for b in box])
    return _maxima(M0, dM, dG, dc, db, dcoul, directions)


def plant(desc: RobotDescription, box: list[Group], s: np.ndarray) -> RobotDescription:
    """The plant at the point ``s`` of the uncertainty box, as a description of its own
    (links scaled, the payload's share added, friction changed)."""
    u = desc.uncertainty
    assert u is not None
    out = desc
    k = 0
    for lu in u.links:
        if lu.relative > 0:
            out = scaled_link(out, lu.link, 1.0 + float(s[k]))
            k += 1
    if u.payload is not None:
        share = float(s[k])
        k += 1
        out = with_payload(out, share)
    viscous = np.zeros(desc.nq)
    coulomb = np.zeros(desc.nq)
    for b, sk in zip(box[k:], s[k:], strict=True):
        viscous += sk * b.viscous
        coulomb += sk * b.coulomb

    def friction(j: Joint) -> Joint:
        if j.index < 0:
            return j
        return dataclasses.replace(j, viscous=j.viscous + viscous[j.index],
                                   coulomb=j.coulomb + coulomb[j.index])
    return dataclasses.replace(out, joints=tuple(friction(j) for j in out.joints))


def reference_bounds(desc: RobotDescription, sm: Samples | None = None) -> Bounds | None:
    """The same maxima at the same samples as :func:`kernel_bounds` (``sm``, default
    :func:`samples`), each plant from its own description through the numpy
    Newton-Euler model (:mod:`ctcgen.model.reference`): M, G and the velocity term of
    every plant, minus the model's. The friction terms are the box's directly (they are
    not in the Newton-Euler model's velocity term)."""
    from ..model.reference import NumericReference, rnea

    box = groups(desc)
    if not box:
        return None
    sm = samples(desc, box) if sm is None else sm
    S, D, nq = sm.q.shape[0], DIRECTIONS, desc.nq
    M0 = NumericReference(desc).mass_matrix(sm.q)
    directions = weighted_directions(M0, sm.directions)
    qd_dirs = directions.reshape(S * D, nq)
    q_dirs = np.repeat(sm.q, D, axis=0)

    def model(d: RobotDescription) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ref = NumericReference(d)
        c = rnea(d, q_dirs, qd_dirs, None, gravity=False, friction=False).reshape(S, D, nq)
        return ref.mass_matrix(sm.q), ref.gravity_vector(sm.q), c

    _, G0, c0 = model(desc)
    dM, dG, dc = [], [], []
    for s in sm.s:
        M, G, c = model(plant(desc, box, s))
        dM.append(M - M0)
        dG.append(G - G0)
        dc.append(c - c0)
    db = sm.s @ np.array([b.viscous for b in box])
    dcoul = sm.s @ np.array([b.coulomb for b in box])
    return _maxima(M0, np.array(dM), np.array(dG), np.array(dc), db, dcoul, directions)


def default_boundary_layer(bounds: Bounds) -> float:
    """epsilon when the description gives none. Inside the layer the law adds the
    linear feedback dv = -rho M^-1 w / epsilon, i.e. (rho / (2 epsilon)) M^-1 to the
    damping of e' (w = (w0 e + e') / 2 for the critically damped gains), at most
    rho / (2 epsilon mass_min); epsilon = 2 rho_1 T / mass_min makes that 1 / (4 T) at
    the design rate 1 / T = :data:`DESIGN_RATE_HZ`, for rho_1 = rho at |a|_M =
    |qd|_M = sqrt(mass_max) (the largest rho of an |a| and a |qd| of 1 in SI units), so
    that the sampled loop does not chatter in the layer. 1 when rho_1 = 0 (no
    uncertainty: any epsilon gives the plain law)."""
    m = math.sqrt(bounds.mass_max)
    r1 = Robust(*bounds.as_tuple(), 1.0).rho(m, m)
    return 2.0 * r1 / (DESIGN_RATE_HZ * bounds.mass_min) if r1 > 0 else 1.0


def design(desc: RobotDescription, bounds: Bounds | None) -> Robust:
    """The constants written into the build (``NAME_ROBUST_DEFAULT``): the sampled bound
    (zero without an uncertainty) and epsilon (the description's, else
    :func:`default_boundary_layer`). Raises DescriptionError when alpha >= 1, which no
    rho can cover, at the ``uncertainty:`` block (in the overlay that gave it, if one
    did)."""
    b = bounds or Bounds(0.0, 0.0, 0.0, 0.0)
    u = desc.uncertainty
    if b.alpha >= 1.0:
        assert u is not None
        raise DescriptionError([Problem(
            u.path or desc.source, u.line, u.col, "uncertainty",
            f"the stated uncertainty lets an eigenvalue of M^-1 dM reach {b.alpha:.3g} in "
            "modulus (>= 1, sampled), which no robust computed-torque law covers (Spong's "
            "alpha < 1: the plant's inertia may not fall to half the model's)",
            "state a smaller uncertainty (a link's mass fraction, the payload's mass)")])
    epsilon = u.boundary_layer if u is not None and u.boundary_layer is not None else \
        default_boundary_layer(b)
    return Robust(*b.as_tuple(), epsilon)
