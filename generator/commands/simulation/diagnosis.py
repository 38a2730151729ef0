"""The diagnosis of a run that blew up: where, which joint, its damping against the
integrator's stable step, and what to change (:class:`ctcgen.core.errors.SimulationDiverged`).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...core.errors import SimulationDiverged
from ..scenario import Scenario

#: C status codes of NAME_simulate that a blow-up produces (NAME_ERR_SINGULAR: the
#: forward dynamics met a non-finite state; NAME_ERR_DIVERGED: the state left its bound).
SINGULAR, DIVERGED = 1, 4


def last_finite(q: np.ndarray, qd: np.ndarray) -> int:
    """Index of the last sample whose state is finite (0 if none is)."""
    finite = np.nonzero(np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1))[0]
    return int(finite[-1]) if finite.size else 0


def blew_up(plant: Any, q: np.ndarray, qd: np.ndarray) -> bool:
    """After NAME_ERR_SINGULAR: did the state blow up within the failing step (M is
    positive definite at the last sane sample), or is M itself singular there?"""
    last = last_finite(q, qd)
    try:
        np.linalg.cholesky(plant.mass_matrix(q[last]))
    except np.linalg.LinAlgError:
        return False
    return True


#: A run beyond its integrator's stable step whose |qd| grows this many times from the
#: first half to the last twentieth is reported as diverging before it reaches the bound.
GROWTH = 100.0


def growing(scenario: Scenario, damping: Any, qd: np.ndarray) -> bool:
    from ...control.rates import STABLE_X

    if damping.stiffest * scenario.dt <= STABLE_X[scenario.integrator] or len(qd) < 40:
        return False
    early = np.max(np.abs(qd[:len(qd) // 2]))
    late = np.max(np.abs(qd[-(len(qd) // 20):]))
    return bool(late > GROWTH * max(early, 1e-300))


def diverged(samples: tuple[np.ndarray, ...], scenario: Scenario, damping: Any,
             gains: Any, growing: bool = False) -> SimulationDiverged:
    """The error of a run that blew up: where, which joint, its b/m, the options."""
    from ...control.rates import STABLE_X

    t, q, qd, _ = samples
    last = last_finite(q, qd)
    when = float(t[last])
    grew = damping.joints[int(np.argmax(np.abs(qd[last])))].name
    integ, dt = scenario.integrator, scenario.dt
    w = damping.worst
    head = (f"simulate: the run {'is diverging by' if growing else 'diverged after'} t = "
            f"{when:.4g} s ({integ}, dt = {dt:g} s; joint {grew} reached |qd| = "
            f"{np.max(np.abs(qd[last])):.3g}{', growing' if growing else ''})")
    if integ != "implicit" and damping.stiffest * dt > STABLE_X[integ]:
        step = damping.largest_stable_step(integ)
        return SimulationDiverged(
            f"{head}: joint {w.name} has b/m = {w.rate:.3g} /s (viscous {w.viscous:g} "
            f"{w.viscous_unit} on {w.inertia:.3g} {w.inertia_unit}), and {integ} is stable "
            f"only for dt < {step:.3g} s with this damping; write integrator: implicit (or "
            f"auto) in the scenario (stable for any damping), or dt: {nice_below(step)} "
            "or less, or reduce the joint's damping")
    kv = float(np.max(gains.kv))
    return SimulationDiverged(
        f"{head}: the damping is not the cause (b dt/m = {damping.stiffest * dt:.3g}, "
        f"{integ} is stable to {STABLE_X[integ]:g}); kv dt = {kv * dt:.3g}: use a smaller dt, "
        "longer settling times, or check the plant")


def nice_below(x: float) -> str:
    """A round number (1, 2 or 5 times a power of ten) not above ``x``."""
    e = math.floor(math.log10(x))
    m = next(m for m in (5, 2, 1) if m * 10.0 ** e <= x)
    return f"{m * 10.0 ** e:g}"
