"""The values of a closed-loop run: :class:`SimulationResult` and, for the adaptive law,
:class:`AdaptiveResult` (the arrays, the scenario, the law and its constants, the summary).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...control.gains import Gains, Robust, UltimateBound
from ..scenario import Scenario
from .summary import JointSummary, estimate_lines, summary_lines


@dataclass(frozen=True)
class SimulationResult:
    """Arrays of one run: t (n+1,), the rest (n+1, nq).

    ``u`` is the controller's effort applied from each sample on (the disturbance
    excluded); the plant is driven by ``u + disturbance``. ``qdd`` is the plant's
    acceleration at each sample, its forward dynamics at (q, qd, u + disturbance) (NaN
    where the state is not finite; None for a result made without it). ``law`` is the
    control law, ``gains`` its gains; for the robust law ``robust`` holds its constants
    and ``bound`` its predicted ultimate bound (None if there is none). ``plant`` names
    the plant when it is not the generated C loop's ("MuJoCo rrbot.urdf"; "" otherwise).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    disturbance: np.ndarray
    joint_names: tuple[str, ...]
    scenario: Scenario
    summary: tuple[JointSummary, ...] = ()
    wall_time: float = 0.0
    qdd: np.ndarray | None = None
    law: str = "computed_torque"
    gains: Gains | None = None
    robust: Robust | None = None
    bound: UltimateBound | None = None
    plant: str = ""

    @property
    def name(self) -> str:
        """The run in comparisons: the law, and the plant when it is not the C loop's."""
        return self.law + (f" on {self.plant}" if self.plant else "")

    def summary_lines(self) -> list[str]:
        return summary_lines(self)

    def weighted_error(self) -> np.ndarray | None:
        """|z| per sample, z = (w0_i e_i, e'_i) over the joints (w0 = sqrt(kp)), the error
        the robust law's ultimate bound is stated in; None without gains."""
        if self.gains is None:
            return None
        w0 = np.sqrt(np.asarray(self.gains.kp, dtype=float))
        e, ed = self.q - self.q_ref, self.qd - self.qd_ref
        return np.asarray(np.sqrt(np.sum((w0 * e) ** 2 + ed ** 2, axis=1)))

    def settled_weighted_error(self) -> float | None:
        """The largest :meth:`weighted_error` over the second half of the run (after the
        transient, where the ultimate bound applies)."""
        z = self.weighted_error()
        if z is None:
            return None
        return float(np.max(z[len(z) // 2:]))


@dataclass(frozen=True)
class AdaptiveResult(SimulationResult):
    """A run of the adaptive law: a :class:`SimulationResult` plus the estimates of the
    base parameters, ``pi_hat`` (n+1, nb), their names ``base_names``, and the simulated
    plant's base parameters ``pi_plant`` (nb,) (the model's base map applied to the
    plant's pi; None when the plant's description is not known). ``sensitivity`` (nb,)
    is the build's g_b (``manifest.json`` ``adaptive.sensitivity``: the mean squared
    effort per unit of pi_b, :mod:`ctcgen.control.adaptive`), which :func:`estimate_scale` reads;
    None where the build has none."""

    pi_hat: np.ndarray | None = None
    base_names: tuple[str, ...] = ()
    pi_plant: np.ndarray | None = None
    sensitivity: np.ndarray | None = None

    def summary_lines(self) -> list[str]:
        return summary_lines(self) + estimate_lines(self)
