"""ctcgen.commands.simulation.results: the weighted error |z| = |(w0 e, e')| the robust
law's ultimate bound is stated in, against a hand computation, and its largest value
after the transient; none without gains; the summary's lines are the result's."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ctcgen.commands.simulation.summary import summary_lines
from ctcgen.control.gains import Gains

from helpers import synthetic_result


def test_weighted_error_is_w0_e_and_e_dot_over_the_joints() -> None:
    res = synthetic_result(2, horizon=0.5)
    assert res.gains is None and res.weighted_error() is None
    assert res.settled_weighted_error() is None
    n = len(res.t)
    rng = np.random.default_rng(1)
    q, qd = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    g = Gains(kp=np.array([4.0, 100.0]), kv=np.array([4.0, 20.0]))
    res = dataclasses.replace(res, q=q, qd=qd, gains=g)
    e, ed = q - res.q_ref, qd - res.qd_ref
    want = np.sqrt((2.0 * e[:, 0]) ** 2 + (10.0 * e[:, 1]) ** 2 + ed[:, 0] ** 2 + ed[:, 1] ** 2)
    np.testing.assert_allclose(res.weighted_error(), want, rtol=1e-15)
    assert res.settled_weighted_error() == pytest.approx(want[n // 2:].max(), rel=1e-15)
    # the transient (first half) does not count: a large early error leaves it unchanged
    shifted = q.copy()
    shifted[: n // 2] += 100.0
    early = dataclasses.replace(res, q=shifted)
    assert early.weighted_error().max() > 100.0
    assert early.settled_weighted_error() == res.settled_weighted_error()


def test_summary_lines_are_the_results() -> None:
    res = synthetic_result(1)
    assert res.summary_lines() == summary_lines(res)
    assert any("settled to 2 % in 0.300 s" in line for line in res.summary_lines())
