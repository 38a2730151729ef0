"""The issue's demo end to end, through the commands (examples/identify_demo.py, smaller).

A "true" arm3 (masses x1.2 / x0.8, COMs moved by about 1 cm, friction and armature that
the description lacks) is the ``plant:`` of a ``ctcgen excite`` scenario; ``ctcgen
simulate --csv`` logs the description's computed-torque law driving it, and ``ctcgen
identify`` fits the log:

- exact (the CSV's qd and qdd, no noise): the base parameters to 1e-6 relative;
- noisy (q +- 1e-4, u +- 2 % of each joint's RMS, qd and qdd dropped): on another
  excitation, the identified kernel predicts the true robot's efforts, and tracks under
  computed torque on the true robot, at least 10 times better than the description.

One run of :func:`identify_demo.run` (module-scoped): 3 builds (the description, the
plant, the identified description), 2 excitations, 2 fits, 3 closed loops.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

from helpers import ROOT, numbers_only_cflags, require

require("scipy")
require("cvxpy")
pytestmark = pytest.mark.slow  # one run of the chain: about 30 s on 2 cores

#: Small: 2 periods of 4 s with 4 harmonics, one start; validation: 1 period of 5 s. (With 3
#: harmonics the optimum leaves the prismatic joint within 2 cm at 1-3 % of its velocity limit,
#: where the true robot's Coulomb friction holds it: nothing to identify its friction from.)
EXCITATION = ("--periods", "2", "--harmonics", "4", "--duration", "8", "--restarts", "1",
              "--seed", "0")
VALIDATION = ("--periods", "1", "--harmonics", "4", "--duration", "5", "--restarts", "1",
              "--seed", "1")


def _demo() -> ModuleType:
    spec = importlib.util.spec_from_file_location("identify_demo",
                                                  ROOT / "examples" / "identify_demo.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def numbers(tmp_path_factory: pytest.TempPathFactory):
    """The chain's numbers and folder. Its builds (the description, the plant, the
    identified robot, all named arm3) compile at numbers_only_cflags: the same numbers
    as the default flags' (the tests compare numbers, not speed), for a fraction of the
    compile."""
    out: Path = tmp_path_factory.mktemp("identify-e2e")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags("arm3"))
        return _demo().run(out, excitation=EXCITATION, validation=VALIDATION, floor=False,
                           plot=False, echo=False), out


def test_exact_log_recovers_the_base_parameters(numbers) -> None:
    n, out = numbers
    assert n.exact_error < 1e-6, (n.exact_error, n.exact_worst)
    assert (out / "exact.yaml").read_text().startswith("# Identified by ctcgen")
    header = (out / "log.csv").read_text().split("\n", 1)[0]
    assert header.startswith("t,q_yaw,q_shoulder,q_extend,qd_yaw,")


def test_noisy_log_predicts_the_true_efforts_ten_times_better(numbers) -> None:
    n, out = numbers
    assert n.prediction[0] > 10 * n.prediction[1], n.prediction
    assert "qd_" not in (out / "noisy.csv").read_text().split("\n", 1)[0]
    assert "equations left out near velocity reversals" in (out / "report.md").read_text()


def test_noisy_log_tracks_ten_times_better(numbers) -> None:
    n, _ = numbers
    assert n.tracking[0] > 10 * n.tracking[1], n.tracking
