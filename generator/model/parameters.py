"""The dynamic parameters pi of u = Y(q, qd, qdd) pi, and their base parameters.

pi holds, for each moving body in joint order (fixed joints merged, as
:func:`ctcgen.model.recursive.merged_bodies` does), the ten parameters of
:data:`~ctcgen.model.recursive.BODY_PARAMETERS` in Pinocchio's order and frame
(``pinocchio.Inertia.toDynamicParameters``), then for each joint its viscous, Coulomb and
armature coefficients: NP = 13 nq. Column names: ``m_<link>``, ``mc_x_<link>``, ...,
``I_zz_<link>`` (link: the joint's child), then ``viscous_<joint>``, ``coulomb_<joint>``,
``armature_<joint>``.

Base parameters (Gautier's numerical method): Y stacked over random states has rank NB
< NP; the base columns are the first NB columns, in the order of pi, that are
independent of the columns before them (the QR criterion of Gautier, 1990: column k is
dependent when the part of it orthogonal to the kept ones is below TOLERANCE of its
norm), and the rest are exact combinations of them, Y_2 = Y_1 K, so that
u = Y_1 pi_b with pi_b = pi_1 + K pi_2. The count NB is cross-checked with the SVD of the
same matrix. This module is numpy only: :func:`ctcgen.model.recursive.RecursiveFormulation`
evaluates Y.
"""
from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from ..description.robot import c_name

#: A column whose part orthogonal to the kept ones is below this fraction of its norm
#: is dependent on them; coefficients of K below COEFFICIENT_TOLERANCE are roundoff.
TOLERANCE = 1e-8
COEFFICIENT_TOLERANCE = 1e-10
#: Random states the base map is computed from (fixed seed: the same map every build).
STATES = 256
SEED = 20240614


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The base parameters of a regressor: pi_b = ``matrix`` @ pi, (nb, np).

    ``columns``: the base columns (indices into pi, increasing); row b of ``matrix`` is
    1 at ``columns[b]``, 0 at the other base columns, and the coefficients of the
    dependent columns it absorbs (K). ``names``: pi's names. ``states``, ``seed``,
    ``tolerance``: how it was computed; ``gap``: the smallest relative residual of a
    kept column over the largest of a dropped one (how clear the rank decision was).
    """

    names: tuple[str, ...]
    columns: tuple[int, ...]
    matrix: np.ndarray
    states: int
    seed: int
    tolerance: float
    gap: float

    @property
    def nb(self) -> int:
        return len(self.columns)

    @property
    def n_params(self) -> int:
        """NP, the length of pi."""
        return len(self.names)

    @property
    def base_names(self) -> tuple[str, ...]:
        """The name of each base parameter: that of its base column."""
        return tuple(self.names[c] for c in self.columns)

    @property
    def unidentifiable(self) -> tuple[str, ...]:
        """The parameters with no effect on u at all (zero columns of Y)."""
        used = np.any(self.matrix != 0.0, axis=0)
        return tuple(n for n, u in zip(self.names, used, strict=True) if not u)

    def to_base(self, pi: np.ndarray) -> np.ndarray:
        """pi_b = matrix @ pi; ``pi`` of shape (np,) or (N, np). Summed term by term in
        the order of pi (a row of ``matrix`` has a few non-zeros), not by BLAS, so that
        the base parameters a build writes are the same bits on every CPU."""
        pi = np.asarray(pi, dtype=float)
        if pi.shape[-1] != self.n_params:
            raise ValueError(f"to_base: pi must have {self.n_params} entries (NP), got shape "
                             f"{pi.shape}")
        out = np.zeros((*pi.shape[:-1], self.nb))
        for b, row in enumerate(self.matrix):
            for k in np.flatnonzero(row):
                out[..., b] += row[k] * pi[..., k]
        return out

    def lines(self, digits: int = 6, values: np.ndarray | None = None) -> list[str]:
        """One line per base parameter, ``b3 = I_zz_link2 + 0.42 m_link3 + ...``
        (coefficients to ``digits`` significant digits), with its value when ``values``
        (pi) is given."""
        base = None if values is None else self.to_base(values)
        out = []
        for b, row in enumerate(self.matrix):
            text = self.names[self.columns[b]]
            for k in np.flatnonzero(row):
                if k == self.columns[b]:
                    continue
                mag = f"{abs(float(row[k])):.{digits}g}"
                text += f" {'-' if row[k] < 0 else '+'} " + (
                    self.names[k] if mag == "1" else f"{mag} {self.names[k]}")
            tail = "" if base is None else f"   = {base[b]:.{digits}g}"
            out.append(f"b{b} = {text}{tail}")
        return out


def _dots(rows: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``rows @ v`` for ``rows`` (k, n) C-contiguous and ``v`` (n,), without BLAS: an
    elementwise product, then numpy's pairwise sum along each row (the same operations
    in the same order on every CPU; see :func:`base_map`)."""
    return np.add.reduce(rows * v, axis=1)


def _combine(rows: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``rows.T @ h`` for ``rows`` (k, n) and ``h`` (k,), without BLAS: an elementwise
    product, then a sum down the columns, row after row."""
    return np.add.reduce(rows * h[:, None], axis=0)


def base_map(Y: np.ndarray, names: tuple[str, ...], *, states: int, seed: int,
             tolerance: float = TOLERANCE) -> BaseParameters:
    """The :class:`BaseParameters` of the stacked regressor ``Y`` (rows: states x
    joints, columns: pi). Raises ValueError when the rank is not clear (the SVD of the
    column-scaled Y disagrees with the count), which a different tolerance or more
    states would settle.

    Every number of the result is the same bits on every host, whatever BLAS/LAPACK
    kernel numpy's OpenBLAS picks for the CPU at run time (those kernels block, vectorise
    and fuse multiply-adds differently per CPU, so ``@``, ``norm`` and ``lstsq`` differ in
    the last digits from one CPU to another): the Gram-Schmidt (classical, applied twice)
    and the back substitution for K use only elementwise products, ``np.add.reduce`` and
    ``sqrt``, whose order of operations numpy fixes. Only the SVD cross-check of the
    rank (of the R of a QR of the scaled columns) calls LAPACK; it decides nothing but
    whether to raise."""
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] != len(names):
        raise ValueError(f"base_map: Y must have {len(names)} columns, got shape {Y.shape}")
    rows, npar = Y.shape
    norms = np.sqrt(np.add.reduce(Y * Y, axis=0))
    live = norms > tolerance * max(float(np.max(norms, initial=0.0)), np.finfo(float).tiny)
    columns = np.ascontiguousarray(Y.T)  # column k of Y as a contiguous row
    basis = np.zeros((npar, rows))  # the orthonormal basis, one row per kept column
    R = np.zeros((npar, npar))  # column k: the scaled column k on the basis before it
    kept: list[int] = []
    residual = np.zeros(npar)
    for k in np.flatnonzero(live):
        Q = basis[:len(kept)]
        c = columns[k] / norms[k]
        h = _dots(Q, c)
        r = c - _combine(Q, h)
        h2 = _dots(Q, r)  # twice is enough (Kahan, Parlett)
        r = r - _combine(Q, h2)
        R[:len(kept), k] = h + h2
        residual[k] = float(np.sqrt(np.add.reduce(r * r)))
        if residual[k] > tolerance:
            R[len(kept), k] = residual[k]
            basis[len(kept)] = r / residual[k]
            kept.append(int(k))
    scaled = Y[:, live] / norms[live]
    # the singular values of the scaled columns from the triangle of LAPACK's Householder
    # QR (the same values, to roundoff, as the tall matrix's own SVD, for a fraction of
    # its time: seconds on a large tree's thousands of rows)
    if scaled.shape[1] == 0:
        rank = 0
    else:
        tri = np.linalg.qr(scaled, mode="r") if rows > scaled.shape[1] else scaled
        rank = int(np.count_nonzero(np.linalg.svd(tri, compute_uv=False)
                                    > tolerance * np.sqrt(rows)))
    if rank != len(kept):
        raise ValueError(f"base parameters: {len(kept)} independent columns in pi's order "
                         f"but rank {rank} by SVD: the regressor is ill-conditioned at "
                         f"tolerance {tolerance:g}")
    dropped = [k for k in range(npar) if k not in kept]
    K = _back_substitute(R[:len(kept)][:, kept], R[:len(kept)][:, dropped])
    # scaled columns c = Y / norm: Y_dropped = Y_1 K with K[b] = c-coefficient * n_d / n_b
    if dropped:
        K = K * norms[dropped][None, :] / norms[kept][:, None]
    K[np.abs(K) < COEFFICIENT_TOLERANCE] = 0.0
    matrix = np.zeros((len(kept), npar))
    matrix[np.arange(len(kept)), kept] = 1.0
    matrix[:, dropped] = K
    gone = [residual[k] for k in np.flatnonzero(live) if k not in kept]
    gap = min(residual[kept], default=1.0) / max(max(gone, default=0.0), np.finfo(float).tiny)
    return BaseParameters(tuple(names), tuple(kept), matrix, states, seed, tolerance,
                          float(gap))


def _back_substitute(R: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with ``R X = B``, ``R`` (n, n) upper triangular, ``B`` (n, m): row by row from
    the last, each with elementwise products and ``np.add.reduce`` (no BLAS)."""
    X = np.zeros(B.shape)
    for i in range(R.shape[0] - 1, -1, -1):
        X[i] = (B[i] - np.add.reduce(R[i, i + 1:, None] * X[i + 1:], axis=0)) / R[i, i]
    return X


def parameter_names(links: list[str], joints: list[str], body: tuple[str, ...],
                    joint: tuple[str, ...]) -> tuple[str, ...]:
    """The names of pi: ``<body parameter>_<link>`` per body, then ``<joint
    parameter>_<joint>`` per joint (``body``, ``joint``: the parameter names)."""
    return (tuple(f"{p}_{lk}" for lk in links for p in body)
            + tuple(f"{p}_{j}" for j in joints for p in joint))


#: Where a joint states no limit, states are sampled within +-UNLIMITED of its kind:
#: +-pi rad for a revolute joint, +-0.5 m for a prismatic one.
UNLIMITED = {"revolute": float(np.pi), "prismatic": 0.5}


def limits_box(lower: np.ndarray, upper: np.ndarray,
               revolute: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box states are sampled in, (lo, hi) of shape (nq,) each: the joints' limits
    (``lower``, ``upper``), else +-pi rad (``revolute``) or +-0.5 m (:data:`UNLIMITED`).
    The one statement of that rule: :func:`sampling_box` applies it to joints."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    wide = np.where(np.asarray(revolute, dtype=bool), UNLIMITED["revolute"],
                    UNLIMITED["prismatic"])
    return (np.where(np.isfinite(lower), lower, -wide),
            np.where(np.isfinite(upper), upper, wide))


class _Limited(Protocol):
    @property
    def lower(self) -> float: ...
    @property
    def upper(self) -> float: ...
    @property
    def type(self) -> str: ...


def sampling_box(joints: Sequence[_Limited]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`limits_box` of ``joints`` (a description's ``actuated`` joints, or anything
    with ``lower``, ``upper`` and ``type``)."""
    return limits_box(np.array([j.lower for j in joints], dtype=float),
                      np.array([j.upper for j in joints], dtype=float),
                      np.array([j.type == "revolute" for j in joints], dtype=bool))


def sample_states(lower: np.ndarray, upper: np.ndarray, revolute: np.ndarray, n: int,
                  seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` random (q, qd, qdd), each (n, nq): q within :func:`limits_box` (the limits,
    else +-pi rad or +-0.5 m), qd in +-3, qdd in +-10 per unit of q."""
    rng = np.random.default_rng(seed)
    lo, hi = limits_box(lower, upper, revolute)
    nq = len(lo)
    return (rng.uniform(lo, hi, (n, nq)), rng.uniform(-3, 3, (n, nq)),
            rng.uniform(-10, 10, (n, nq)))


@dataclass(frozen=True)
class Layout:
    """Where each parameter sits in pi (NP = 13 nq): :data:`BODY` per moving body (m, m c,
    I; ``body(i)``), then :data:`JOINT` per joint (viscous, Coulomb, armature;
    ``joint(j)``). The one statement of that layout; the manifest's "parameters" /
    "layout" (:meth:`manifest`) carries it to the templates, the bindings and identify."""

    nq: int
    BODY: ClassVar[int] = 10
    JOINT: ClassVar[int] = 3
    JOINT_FIELDS: ClassVar[tuple[str, ...]] = ("viscous", "coulomb", "armature")

    @property
    def n_body(self) -> int:
        """The length of pi's body part (10 nq)."""
        return self.BODY * self.nq

    @property
    def n_params(self) -> int:
        """NP, the length of pi (13 nq)."""
        return (self.BODY + self.JOINT) * self.nq

    def body(self, i: int) -> slice:
        """Body ``i``'s ten entries."""
        return slice(self.BODY * i, self.BODY * i + self.BODY)

    def joint(self, j: int) -> slice:
        """Joint ``j``'s viscous, Coulomb and armature entries."""
        start = self.n_body + self.JOINT * j
        return slice(start, start + self.JOINT)

    def index(self, field: str, j: int) -> int:
        """The entry of joint ``j``'s ``field`` (one of :data:`JOINT_FIELDS`)."""
        return self.n_body + self.JOINT * j + self.JOINT_FIELDS.index(field)

    def of(self, field: str) -> slice:
        """Every joint's ``field`` entry (``pi[layout.of("viscous")]``: (nq,))."""
        return slice(self.index(field, 0), self.n_params, self.JOINT)

    @classmethod
    def of_params(cls, n_params: int) -> Layout:
        """The layout of a pi of ``n_params`` entries."""
        nq, rest = divmod(n_params, cls.BODY + cls.JOINT)
        if rest:
            raise ValueError(f"pi has {n_params} entries, not a multiple of "
                             f"{cls.BODY + cls.JOINT} (10 per body, 3 per joint)")
        return cls(nq)

    def manifest(self) -> dict[str, int]:
        """The manifest's "parameters" / "layout": the strides and first entries."""
        return {"body": self.BODY, "joint": self.JOINT, "n_body": self.n_body,
                "np": self.n_params,
                **{f: self.index(f, 0) for f in self.JOINT_FIELDS}}

    @classmethod
    def from_manifest(cls, entry: dict[str, Any]) -> Layout:
        """The layout a manifest's "parameters" entry records (an older manifest without
        "layout": from the number of names)."""
        if "layout" not in entry:
            return cls.of_params(len(entry["names"]))
        layout = cls(entry["layout"]["n_body"] // entry["layout"]["body"])
        if layout.manifest() != entry["layout"]:
            raise ValueError(f"the manifest's parameter layout {entry['layout']} is not "
                             f"this ctcgen's {layout.manifest()}; rebuild")
        return layout


@dataclass(frozen=True, eq=False)
class Parameters:
    """pi of a model: its names and values (the description's), and its base
    parameters."""

    names: tuple[str, ...]
    values: np.ndarray
    base: BaseParameters

    @property
    def layout(self) -> Layout:
        """pi's :class:`Layout`."""
        return Layout.of_params(len(self.names))

    @property
    def links(self) -> list[str]:
        """The moving bodies' link names, in pi's order (from the names ``m_<link>``)."""
        return [self.names[self.layout.body(i).start][len("m_"):]
                for i in range(self.layout.nq)]

    def manifest(self, literal: Callable[[float], str]) -> dict[str, Any]:
        """The manifest's "parameters" entry (``literal``: a float as a C literal); the
        base map as "combinations": per base parameter, its [column, coefficient] pairs
        (the non-zero entries of its row of ``base.matrix``)."""
        b = self.base
        base_values = b.to_base(self.values)
        layout = self.layout
        nq = layout.nq
        links = self.links
        joints = [self.names[layout.index("viscous", j)][len("viscous_"):] for j in range(nq)]
        columns = [f"{layout.body(i).start}-{layout.body(i).stop - 1}: body {_c_text(lk)}: "
                   + ", ".join(n[:len(n) - len(lk) - 1] for n in self.names[layout.body(i)])
                   for i, lk in enumerate(links)]
        columns += [f"{layout.joint(j).start}-{layout.joint(j).stop - 1}: joint "
                    f"{_c_text(jn)}: " + ", ".join(Layout.JOINT_FIELDS)
                    for j, jn in enumerate(joints)]
        c_names = BaseParameters(tuple(c_name(n) for n in self.names), b.columns, b.matrix,
                                 b.states, b.seed, b.tolerance, b.gap)
        return {"names": list(self.names), "columns": columns, "layout": layout.manifest(),
                "c_names": list(c_names.names),
                "default": self.values.tolist(),
                "default_literals": [literal(x) for x in self.values],
                "base": {"nb": b.nb, "columns": list(b.columns), "names": list(b.base_names),
                         "combinations": [[[int(k), float(row[k])] for k in np.flatnonzero(row)]
                                          for row in b.matrix],
                         "lines": b.lines(12), "c_lines": c_names.lines(12),
                         "default": base_values.tolist(),
                         "default_literals": [literal(x) for x in base_values],
                         "states": b.states, "seed": b.seed, "tolerance": b.tolerance,
                         "gap": b.gap,
                         "unidentifiable": list(b.unidentifiable)}}


def base_from_manifest(entry: dict[str, Any]) -> BaseParameters:
    """The :class:`BaseParameters` a manifest's "parameters" entry records."""
    base = entry["base"]
    matrix = np.zeros((base["nb"], len(entry["names"])))
    for b, terms in enumerate(base["combinations"]):
        for k, c in terms:
            matrix[b, k] = c
    return BaseParameters(tuple(entry["names"]), tuple(base["columns"]), matrix,
                          base["states"], base["seed"], base["tolerance"], base["gap"])


def _c_text(name: str) -> str:
    """``name`` for a C comment: its C form, then the original quoted in ASCII (no
    ``*/``) where it differs, as the header lists the joints."""
    ident, quoted = c_name(name), json.dumps(name).replace("*/", "*\\/")
    return ident if ident == name else f"{ident} {quoted}"
