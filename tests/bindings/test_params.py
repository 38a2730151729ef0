"""The Kernel's runtime parameters (ctcgen.bindings.params, ``--params runtime``): a
payload that no rigid body has (a value not finite, negative mass, inertia not positive
semi-definite or breaking a triangle inequality) is refused by ``Kernel.add_payload`` with
the description's message and by C (``NAME_params_add_payload``) with ERR_ARGUMENT, p
unchanged; C accepts exactly the inertias a body has (on a robot of example-robot-data,
TwoDofs). The runtime kernels' numbers against literal builds are in
tests/codegen/test_runtime_params.py."""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ctcgen
from ctcgen.core.codes import RETURN_CODES
from ctcgen.core.errors import DescriptionError
from ctcgen.description.loader import load_description

from helpers import at_root, robot_data

ERR_ARGUMENT = next(c.value for c in RETURN_CODES if c.name == "ERR_ARGUMENT")


def _build(source: Path | str, out: Path, **options: Any) -> Any:
    with at_root():
        ctcgen.build(source, out, force=True, **options)
    return ctcgen.load(out)


# ---------------------------------------------------------------- payloads that no body has

TWODOF = "asr_twodof_description/urdf/TwoDofs.urdf"  # example-robot-data, 2 joints
# (mass, com, inertia) that no rigid body has, each with the field the message names
NOT_A_BODY = [
    (0.1, (0, 0, 0), (1, 1, 1, 0, 0, math.nan), "inertia[5]: nan is not a finite number"),
    (0.1, (0, math.nan, 0), (0,) * 6, "com[1]: nan is not a finite number"),
    (0.1, (math.inf, 0, 0), (0,) * 6, "com[0]: inf is not a finite number"),
    (math.inf, (0, 0, 0), (0,) * 6, "mass: inf is not a finite number"),
    (-0.5, (0, 0, 0), (0,) * 6, "mass: must be >= 0, got -0.5"),
    (0.1, (0, 0, 0), (-1, 1, 1, 0, 0, 0), "inertia: inertia is not positive semi-definite"),
    (0.1, (0, 0, 0), (1e-3, 1e-3, 1e-3, 2e-3, 0, 0), "inertia: inertia is not positive "
     "semi-definite"),
    (0.1, (0, 0, 0), (1, 1, 3, 0, 0, 0), "inertia: payload: principal moments [1, 1, 3] "
     "break the triangle inequality I1 + I2 >= I3"),
    (0.0, (0, 0, 0), (1e-3, 1e-3, 1e-3, 0, 0, 0), "mass: a payload with zero mass must have "
     "zero inertia"),
]


def _twodof_urdf() -> Path:
    return robot_data(TWODOF)


@pytest.fixture(scope="module")
def twodof(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    urdf = _twodof_urdf()
    return urdf, _build(urdf, tmp_path_factory.mktemp("twodof") / "out", params="runtime")


@pytest.fixture(scope="module")
def twodof_float(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    urdf = _twodof_urdf()
    return urdf, _build(urdf, tmp_path_factory.mktemp("twodof_float") / "out",
                        params="runtime", precision="float")


def _c_add_payload(rt: Any, body: int, mass: float, com: Any, inertia: Any) -> int:
    ffi, real = rt._ffi, "float" if rt.dtype == np.float32 else "double"
    return int(getattr(rt._lib, f"{rt.name}_params_add_payload")(
        rt._p_struct, body, mass, ffi.new(f"{real}[3]", [float(x) for x in com]),
        ffi.new(f"{real}[6]", [float(x) for x in inertia])))


@pytest.mark.parametrize("case", NOT_A_BODY, ids=lambda c: c[3].split(":")[0])
def test_a_payload_that_no_body_has_is_refused(twodof: tuple[Path, Any],
                                               case: tuple[Any, ...]) -> None:
    """Python: a ValueError naming the value, with the description's message; C
    (NAME_params_add_payload through the extension): ERR_ARGUMENT; p unchanged by both."""
    _, rt = twodof
    mass, com, inertia, message = case
    before = rt.params.copy()
    for body in range(rt.nq):
        with pytest.raises(ValueError, match="^add_payload: " + re.escape(message)):
            rt.add_payload(body, mass, com, inertia)
        assert _c_add_payload(rt, body, mass, com, inertia) == ERR_ARGUMENT
        np.testing.assert_array_equal(rt.params, before)


def test_payload_messages_are_the_descriptions(twodof: tuple[Path, Any],
                                               tmp_path: Path) -> None:
    """The same inertia as an uncertainty payload of the description: the same problem
    and fix, at the overlay's place."""
    urdf, rt = twodof
    link = rt.manifest["runtime_params"]["bodies"][1]["link"]
    for mass, inertia in ((0.1, (-1, 1, 1, 0, 0, 0)), (0.1, (1, 1, 3, 0, 0, 0))):
        with pytest.raises(ValueError) as python:
            rt.add_payload(1, mass, (0, 0, 0), inertia)
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        ov = tmp_path / "o.yaml"
        ov.write_text(f"uncertainty:\n  payload:\n    link: {link}\n    mass: {mass}\n"
                      f"    inertia: {{{', '.join(f'{k}: {v}' for k, v in zip(keys, inertia))}}}\n")
        with pytest.raises(DescriptionError) as described:
            load_description(urdf, overlay=ov)
        (problem,) = described.value.problems
        assert (problem.path, problem.line, problem.field) == (str(ov), 5,
                                                               "uncertainty.payload.inertia")
        assert str(python.value) == f"add_payload: inertia: {problem.problem}; {problem.fix}"


@pytest.mark.parametrize("precision", ["double", "float"])
def test_c_refuses_exactly_the_inertias_no_body_has(precision: str,
                                                    request: pytest.FixtureRequest) -> None:
    """Random symmetric tensors (half of them physical): NAME_params_add_payload accepts
    those whose principal moments (numpy's eigvalsh, an independent test) are >= 0 and
    meet the triangle inequalities, refuses the others (away from the boundary by more
    than the tolerance: 1e-9 relative in double, 1e-4 in float); boundary cases (a rod,
    a thin disc, a point mass, rotated) are accepted; M stays positive definite."""
    _, rt = request.getfixturevalue("twodof" if precision == "double" else "twodof_float")
    boundary = 1e-9 if precision == "double" else 1e-4
    rng = np.random.default_rng(23)
    q = rng.uniform(-1, 1, size=(8, rt.nq))
    verdicts: list[bool] = []
    try:
        for trial in range(400):
            R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
            moments = rng.uniform(-0.2, 1, 3) * 10.0 ** rng.uniform(-6, 1)
            if trial % 2:  # a physical tensor: moments from a point cloud's second moments
                s = rng.uniform(0, 1, 3) * 10.0 ** rng.uniform(-6, 1)
                moments = np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
            T = R @ np.diag(moments) @ R.T
            inertia = (T[0, 0], T[1, 1], T[2, 2], T[0, 1], T[0, 2], T[1, 2])
            e = np.sort(moments)
            physical = e[0] >= 0 and e[0] + e[1] >= e[2]
            margin = min(abs(e[0] + e[1] - e[2]), abs(e[0])) / np.max(np.abs(e))
            if margin < boundary:
                continue  # too close to the boundary for either test to be exact
            before = rt.params.copy()
            rc = _c_add_payload(rt, trial % rt.nq, 0.3, (0.01, -0.02, 0.03), inertia)
            assert rc == (0 if physical else ERR_ARGUMENT), (moments, rc)
            verdicts.append(physical)
            if not physical:
                np.testing.assert_array_equal(rt.params, before)
        assert 150 < sum(verdicts) < len(verdicts) - 50 and len(verdicts) > 350
        for moments in ((0.0, 1.0, 1.0), (0.5, 0.5, 1.0), (0.0, 0.0, 0.0)):
            for R in (np.eye(3), np.linalg.qr(rng.normal(size=(3, 3)))[0]):
                T = R @ np.diag(moments) @ R.T
                inertia = (T[0, 0], T[1, 1], T[2, 2], T[0, 1], T[0, 2], T[1, 2])
                assert _c_add_payload(rt, 0, 0.3, (0, 0, 0), inertia) == 0, moments
                rt.add_payload(1, 0.3, (0, 0, 0), inertia)  # Python accepts them too
        for x in q.astype(rt.dtype):
            assert np.linalg.eigvalsh(rt.mass_matrix(x).astype(float))[0] > 0
    finally:
        rt.params_default()
