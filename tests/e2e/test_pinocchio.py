"""Every kernel against Pinocchio (test-only dependency), on real URDF robots from
example-robot-data and on our YAML examples exported to URDF.

At >= 100 random states per robot, the normwise relative error must be <= 1e-9:
inverse_dynamics vs rnea, mass_matrix vs crba (Pinocchio fills the upper triangle;
we mirror it), gravity_vector vs computeGeneralizedGravity, coriolis_matrix vs
computeCoriolisMatrix, forward_dynamics vs aba, inverse_dynamics_derivatives vs
computeRNEADerivatives (du/dq, du/dqd), forward_dynamics_derivatives vs
computeABADerivatives (dqdd/dq, dqdd/dqd, M^-1), each output at its own scale.
Armature is set on both sides; friction is zero for these comparisons (Pinocchio has
none) and checked separately against the damping and friction Pinocchio reads from the
URDF.
"""
from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ctcgen.bindings.kernel import load_kernel
from ctcgen.commands.verify import relative_error
from ctcgen.description import load_description
from ctcgen.description.urdf import to_urdf
from ctcgen.pipeline.stages import build_description

from helpers import ROOT, URDFS, numbers_only_cflags, require, robots_dir

pin = require("pinocchio")

RTOL = 1e-9
STATES = 100


#: The functions compared with Pinocchio's here (Pair.compare, _regressor_error).
COMPARED = ("inverse_dynamics", "mass_matrix", "gravity_vector", "coriolis_matrix",
            "forward_dynamics", "inverse_dynamics_derivatives", "forward_dynamics_derivatives",
            "regressor")


def _build(desc, out: Path):
    """This module compares numbers, not speed: its builds compile at -O0 in C99, one copy
    of the expression code (helpers.numbers_only_cflags: the same IEEE results as the
    default flags), do not measure resources.json and hold only the functions compared
    (``functions=``, ``build --functions``: the same numbers, bit for bit, without the
    laws' derivatives, the _sl regressors and the adaptive functions). The default flags
    and whole builds are built and checked by tests/e2e/test_urdf_sweep.py and
    tests/e2e/test_generated.py."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CTCGEN_CFLAGS", numbers_only_cflags(desc.name))
        build_description(desc, out, resources=False, functions=COMPARED)
    return load_kernel(out)




class Pair:
    """Our kernel and Pinocchio's model of one URDF, with joints matched by name."""

    def __init__(self, urdf: Path, desc, tmp: Path):
        rng = np.random.default_rng(0)
        # armature on both sides; no friction (Pinocchio's algorithms have none)
        joints = tuple(dataclasses.replace(j, viscous=0.0, coulomb=0.0,
                                           armature=float(rng.uniform(0.0, 0.05)) if
                                           j.type != "fixed" else 0.0) for j in desc.joints)
        self.desc = dataclasses.replace(desc, joints=joints)
        self.k = _build(self.desc, tmp / self.desc.name)
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        names = list(self.model.names)
        self.joint_ids = [names.index(name) for name in self.desc.joint_names]
        assert self.model.nv == self.desc.nq
        self.iv = [self.model.joints[i].idx_v for i in self.joint_ids]
        for j, iv in zip(self.desc.actuated, self.iv):
            self.model.armature[iv] = j.armature

    def pin_q(self, q: np.ndarray) -> np.ndarray:
        out = pin.neutral(self.model)
        for i, jid in enumerate(self.joint_ids):
            jm = self.model.joints[jid]
            if jm.nq == 2:  # continuous joint: (cos, sin)
                out[jm.idx_q:jm.idx_q + 2] = np.cos(q[i]), np.sin(q[i])
            else:
                out[jm.idx_q] = q[i]
        return out

    def pin_v(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.iv] = v
        return out

    def ours(self, x: np.ndarray) -> np.ndarray:  # Pinocchio's v-vector -> our order
        return x[self.iv]

    def ours_matrix(self, m: np.ndarray) -> np.ndarray:
        return m[np.ix_(self.iv, self.iv)]

    def states(self, n: int, seed: int = 1) -> tuple[np.ndarray, ...]:
        rng = np.random.default_rng(seed)
        lo = np.array([j.lower if np.isfinite(j.lower) else -np.pi for j in self.desc.actuated])
        hi = np.array([j.upper if np.isfinite(j.upper) else np.pi for j in self.desc.actuated])
        nq = self.desc.nq
        return (rng.uniform(lo, hi, (n, nq)), rng.uniform(-2, 2, (n, nq)),
                rng.uniform(-5, 5, (n, nq)), rng.uniform(-5, 5, (n, nq)))

    def compare(self, n: int = STATES) -> dict[str, float]:
        q, qd, qdd, u = self.states(n)
        model, data, k = self.model, self.data, self.k
        want: dict[str, list[np.ndarray]] = {f: [] for f in (
            "rnea", "crba", "gravity", "coriolis", "aba", "drnea_dq", "drnea_dv", "daba_dq",
            "daba_dv", "daba_dtau")}
        for i in range(n):
            pq, pv, pa, pu = self.pin_q(q[i]), self.pin_v(qd[i]), self.pin_v(qdd[i]), \
                self.pin_v(u[i])
            want["rnea"].append(self.ours(pin.rnea(model, data, pq, pv, pa).copy()))
            M = pin.crba(model, data, pq).copy()
            M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
            want["crba"].append(self.ours_matrix(M))
            want["gravity"].append(self.ours(pin.computeGeneralizedGravity(model, data,
                                                                           pq).copy()))
            want["coriolis"].append(self.ours_matrix(pin.computeCoriolisMatrix(model, data, pq,
                                                                               pv).copy()))
            want["aba"].append(self.ours(pin.aba(model, data, pq, pv, pu).copy()))
            d_dq, d_dv, _ = pin.computeRNEADerivatives(model, data, pq, pv, pa)
            want["drnea_dq"].append(self.ours_matrix(d_dq.copy()))
            want["drnea_dv"].append(self.ours_matrix(d_dv.copy()))
            d_dq, d_dv, d_dtau = pin.computeABADerivatives(model, data, pq, pv, pu)
            want["daba_dq"].append(self.ours_matrix(d_dq.copy()))
            want["daba_dv"].append(self.ours_matrix(d_dv.copy()))
            d_dtau = np.triu(d_dtau) + np.triu(d_dtau, 1).T  # in case only the upper is set
            want["daba_dtau"].append(self.ours_matrix(d_dtau))
        du_dq, du_dqd = k.inverse_dynamics_derivatives(q, qd, qdd)
        fd_dq, fd_dqd, M_inv = k.forward_dynamics_derivatives(q, qd, u)
        return {
            "inverse_dynamics": relative_error(k.inverse_dynamics(q, qd, qdd),
                                               np.array(want["rnea"])),
            "mass_matrix": relative_error(k.mass_matrix(q), np.array(want["crba"])),
            "gravity_vector": relative_error(k.gravity_vector(q), np.array(want["gravity"])),
            "coriolis_matrix": relative_error(k.coriolis_matrix(q, qd),
                                              np.array(want["coriolis"])),
            "forward_dynamics": relative_error(k.forward_dynamics(q, qd, u),
                                               np.array(want["aba"])),
            "inverse_dynamics_derivatives": max(
                relative_error(du_dq, np.array(want["drnea_dq"])),
                relative_error(du_dqd, np.array(want["drnea_dv"]))),
            "forward_dynamics_derivatives": max(
                relative_error(fd_dq, np.array(want["daba_dq"])),
                relative_error(fd_dqd, np.array(want["daba_dv"])),
                relative_error(M_inv, np.array(want["daba_dtau"]))),
        }


def _load(path: Path, mimic: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Allegro's inertia breaks triangle inequalities
        return load_description(path, mimic=mimic)


@pytest.fixture(scope="module")
def urdf_pair(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Pair]:
    """``urdf_pair(robot)``: the Pair of a URDF of URDFS, built once per module (the
    kernel comparison and the regressor comparison share the build)."""
    pairs: dict[str, Pair] = {}

    def get(robot: str) -> Pair:
        if robot not in pairs:
            rel, mimic = URDFS[robot]
            urdf = robots_dir() / rel
            pairs[robot] = Pair(urdf, _load(urdf, mimic), tmp_path_factory.mktemp(robot))
        return pairs[robot]
    return get


@pytest.fixture(scope="module")
def yaml_pair(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Pair]:
    """``yaml_pair(name)``: the Pair of examples/NAME.yaml exported to URDF, built once
    per module (the kernel comparison and the regressor comparison share the build)."""
    pairs: dict[str, Pair] = {}

    def get(name: str) -> Pair:
        if name not in pairs:
            desc = load_description(ROOT / "examples" / f"{name}.yaml")
            tmp = tmp_path_factory.mktemp(name)
            urdf = tmp / f"{name}.urdf"
            urdf.write_text(to_urdf(desc))
            pairs[name] = Pair(urdf, desc, tmp)
        return pairs[name]
    return get


@pytest.mark.parametrize("robot", [pytest.param(r, marks=pytest.mark.slow) if r == "panda" else r
                                   for r in URDFS])
def test_urdf_robot_matches_pinocchio(robot: str, urdf_pair) -> None:
    pair = urdf_pair(robot)
    errors = pair.compare()
    assert max(errors.values()) <= RTOL, errors


@pytest.mark.parametrize("name", ["pendulum", "double_pendulum", "arm3", "hand"])
def test_yaml_examples_match_pinocchio_via_urdf_export(name: str, yaml_pair) -> None:
    """Our own format, cross-checked: the description exported to URDF, read by Pinocchio."""
    errors = yaml_pair(name).compare()
    assert max(errors.values()) <= RTOL, errors


def test_friction_matches_the_urdf_dynamics_tags() -> None:
    """u_f = -(damping qd + friction sign(qd)), with the values Pinocchio reads: the
    build's friction_force (the recursive formulation's CasADi Function, which the C is
    generated from; a 7-joint arm has no Lagrangian one), evaluated without compiling
    the Panda (12 CPU s): the compiled C of friction_force is checked against the
    references on the examples (tests/codegen/test_kernels.py)."""
    from ctcgen.codegen.kernels import recursive_kernels

    urdf = robots_dir() / URDFS["panda"][0]
    desc = _load(urdf, "independent")
    ks = recursive_kernels(desc, names=frozenset({"friction_force"}))
    model = pin.buildModelFromUrdf(str(urdf))
    names = list(model.names)
    iv = [model.joints[names.index(n)].idx_v for n in desc.joint_names]
    damping, friction = np.asarray(model.damping)[iv], np.asarray(model.friction)[iv]
    assert np.any(damping > 0)
    qd = np.random.default_rng(2).uniform(-2, 2, (50, desc.nq))
    got = np.array([np.asarray(ks.evaluate("friction_force", row)).ravel() for row in qd])
    np.testing.assert_allclose(got, -(damping * qd + friction * np.sign(qd)), rtol=1e-15)


def _regressor_error(pair: Pair, n: int = STATES) -> float:
    """The body columns of our regressor against pinocchio.computeJointTorqueRegressor
    (rows and column blocks matched by joint name; fixed joints merged on both sides)."""
    q, qd, qdd, _ = pair.states(n, seed=3)
    nq = pair.desc.nq
    cols = [c for jid in pair.joint_ids for c in range(10 * (jid - 1), 10 * jid)]
    want = np.array([pin.computeJointTorqueRegressor(
        pair.model, pair.data, pair.pin_q(q[i]), pair.pin_v(qd[i]), pair.pin_v(qdd[i]))
        [np.ix_(pair.iv, cols)] for i in range(n)])
    got = pair.k.regressor(q, qd, qdd)[:, :, :10 * nq]
    return relative_error(got, want)


@pytest.mark.parametrize("robot", [pytest.param(r, marks=pytest.mark.slow) if r == "panda" else r
                                   for r in URDFS])
def test_regressor_matches_pinocchio(robot: str, urdf_pair) -> None:
    assert _regressor_error(urdf_pair(robot)) <= RTOL


@pytest.mark.parametrize("name", ["double_pendulum", "arm3", "hand"])
def test_regressor_of_yaml_examples_matches_pinocchio(name: str, yaml_pair) -> None:
    assert _regressor_error(yaml_pair(name)) <= RTOL


def test_regressor_of_rrbot_matches_pinocchio(tmp_path: Path) -> None:
    urdf = ROOT / "examples" / "rrbot.urdf"
    assert _regressor_error(Pair(urdf, load_description(urdf), tmp_path)) <= RTOL
