"""ctcgen.commands.simulation.diagnosis: telling a blow-up from a singular mass matrix,
the last finite sample, a run that grows before it reaches the bound, and the round
step the message suggests. The messages of a diverged C run are in
tests/commands/test_simulate.py (they need a built kernel)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ctcgen.commands.scenario import default_scenario
from ctcgen.commands.simulation.diagnosis import GROWTH, growing, last_finite, nice_below
from ctcgen.description import load_description

from helpers import ROOT


def test_singular_mass_matrix_is_told_apart_from_a_blow_up() -> None:
    """NAME_ERR_SINGULAR after a blow-up is a divergence; at a sane state whose M is
    not positive definite, it is the plant's mass matrix."""
    from ctcgen.commands.simulation.diagnosis import blew_up

    class Plant:
        def __init__(self, M: np.ndarray):
            self.M = M

        def mass_matrix(self, q: np.ndarray) -> np.ndarray:
            return self.M

    q = np.array([[0.1], [0.2], [np.nan]])
    qd = np.array([[0.0], [1e11], [np.nan]])
    assert blew_up(Plant(np.eye(1)), q, qd)
    assert not blew_up(Plant(-np.eye(1)), q, qd)


def test_last_finite_sample() -> None:
    q = np.array([[0.0, 1.0], [0.5, 1.0], [np.inf, 1.0], [np.nan, np.nan]])
    qd = np.zeros_like(q)
    assert last_finite(q, qd) == 1
    qd[1, 0] = np.nan
    assert last_finite(q, qd) == 0
    assert last_finite(q[2:], qd[2:]) == 0  # none is: the first


@pytest.mark.parametrize(("x", "text"), [(0.0139, "0.01"), (0.0251, "0.02"), (7.9, "5"),
                                         (1.0, "1"), (0.00099, "0.0005"), (2e-7, "2e-07")])
def test_nice_below(x: float, text: str) -> None:
    assert nice_below(x) == text and float(text) <= x


@dataclasses.dataclass
class _Damping:
    stiffest: float


def test_growing_needs_an_unstable_step_and_a_hundredfold_growth() -> None:
    sc = dataclasses.replace(default_scenario(load_description(ROOT / "examples" /
                                                               "pendulum.yaml")),
                             integrator="rk4", dt=0.01)
    qd = np.ones((200, 1))
    qd[-10:] = 1.01 * GROWTH
    assert growing(sc, _Damping(stiffest=1e4), qd)  # b dt / m = 100: beyond rk4's 2.79 (STABLE_X)
    assert not growing(sc, _Damping(stiffest=1.0), qd)  # stable step: never "growing"
    qd[-10:] = 0.99 * GROWTH
    assert not growing(sc, _Damping(stiffest=1e4), qd)
    assert not growing(sc, _Damping(stiffest=1e4), np.ones((39, 1)))  # too short to say
