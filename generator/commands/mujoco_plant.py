"""MuJoCo as the plant: a scenario's closed loop with the generated law (the compiled
extension) as the controller and MuJoCo's simulation of a model (MJCF, or a URDF that
MuJoCo loads) as the robot.

Each control period (the scenario's ``control_every`` steps, zero-order hold) the law is
evaluated at MuJoCo's state; its effort (clamped to the description's effort limits with
``saturation: true``) plus the scenario's disturbance is applied as generalized force on
the law's joints (``qfrc_applied``), and :func:`mujoco.mj_step` advances the model by the
scenario's ``dt`` with the model's own integrator, joint limits, contacts, passive forces
(damping, springs, armature, frictionloss) and constraint solver. MuJoCo's actuators are
switched off (mjDSBL_ACTUATION: a position actuator would act even at zero control): the
law commands joint efforts, as a torque-controlled drive does.

The joints are matched by name: every joint of the law must be a hinge or slide joint of
the model; a model with other degrees of freedom (a free or ball joint, a joint the law
does not control) is refused, since the law would not be exact for it.

The result is a :class:`~ctcgen.commands.simulation.results.SimulationResult` like the
built-in loop's: the same summary, figure, CSV, JSON and animation. ``qdd`` is MuJoCo's
``qacc`` at each sample.
"""
from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.errors import CtcgenError
from ..description.robot import RobotDescription
from .scenario import Scenario, law_problem
from .simulate import (
    PROGRESS_AFTER,
    _inputs,
    _progress_bar,
    _with_settling_time,
    robust_constants,
    scenario_gains,
)
from .simulation.results import SimulationResult
from .simulation.summary import with_summary

#: A state beyond this (|q| or |qd|) has diverged, as NAME_SIM_BOUND says for the C loop.
SIM_BOUND = 1e12
#: Steps between the checks of the state (and the progress bar's updates).
CHECK_EVERY = 1000

#: MuJoCo's joint types that are one degree of freedom (mjtJoint: slide 2, hinge 3).
ONE_DOF = {2: "slide", 3: "hinge"}
JOINT_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}
INTEGRATORS = {0: "Euler", 1: "RK4", 2: "implicit", 3: "implicitfast"}


@dataclass(frozen=True)
class MujocoPlant:
    """A MuJoCo model and where each of the law's joints is in it: ``qpos`` and ``dof``
    (nq,) indices into ``data.qpos`` and ``data.qvel``/``qfrc_applied``; ``path`` as
    given."""

    model: Any
    data: Any
    qpos: np.ndarray
    dof: np.ndarray
    path: str

    @property
    def integrator(self) -> str:
        return INTEGRATORS.get(int(self.model.opt.integrator), str(self.model.opt.integrator))


def load_plant(path: str | os.PathLike[str], joint_names: tuple[str, ...]) -> MujocoPlant:
    """The MuJoCo model at ``path`` (MJCF or URDF), its joints matched to ``joint_names``.

    Raises :class:`CtcgenError` in one line: MuJoCo missing, a model it cannot load, a
    joint of the law the model lacks or has as another type, or a degree of freedom of
    the model that the law does not control.
    """
    try:
        import mujoco
    except ImportError:
        raise CtcgenError("--plant-mujoco needs the mujoco package: python -m pip install "
                          "mujoco") from None
    shown = os.fspath(path)
    try:
        model = mujoco.MjModel.from_xml_path(shown)
    except (ValueError, OSError) as exc:  # MuJoCo's parse and compile errors
        first = " ".join(str(exc).split())
        raise CtcgenError(f"{shown}: MuJoCo cannot load it: {first}") from None
    qpos, dof, problems = [], [], []
    for name in joint_names:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            problems.append(f"has no joint {name!r}")
            continue
        kind = int(model.jnt_type[j])
        if kind not in ONE_DOF:
            problems.append(f"joint {name!r} is a {JOINT_TYPES.get(kind, kind)} joint, not a "
                            "hinge or slide")
            continue
        qpos.append(int(model.jnt_qposadr[j]))
        dof.append(int(model.jnt_dofadr[j]))
    extra = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
             for j in range(model.njnt) if int(model.jnt_dofadr[j]) not in dof]
    if extra and not problems:
        problems.append(f"has joints the law does not control ({', '.join(extra)}): "
                        "weld them (remove the joint) or control them")
    if problems:
        raise CtcgenError(f"{shown}: the MuJoCo model " + "; ".join(problems) +
                          "; the plant must have exactly the law's joints, by name")
    return MujocoPlant(model, mujoco.MjData(model), np.array(qpos), np.array(dof), shown)


def simulate_mujoco(kernel_or_dir: Any, model: str | os.PathLike[str],
                    scenario: Scenario | str | os.PathLike[str] | None = None, *,
                    description: RobotDescription | str | os.PathLike[str] | None = None,
                    law: str | None = None, progress: bool = False) -> SimulationResult:
    """Run ``scenario`` with the kernel's law against MuJoCo's simulation of ``model``.

    The scenario's ``dt`` becomes the model's timestep; its ``integrator`` does not apply
    (MuJoCo integrates with the model's, ``MujocoPlant.integrator``); a scenario plant
    (``plant:``) is refused (the MuJoCo model is the plant). Laws: each but the adaptive
    one (its estimates are integrated in its own loop).
    """
    import mujoco

    kernel, _, scenario = _inputs(kernel_or_dir, scenario, description)
    law = law or scenario.law
    problem = law_problem(law)
    if problem is not None:
        raise CtcgenError(f"simulate: {problem}")
    if law in ("adaptive", "composite"):
        raise CtcgenError(f"simulate --plant-mujoco: the {law} law runs in its own loop "
                          f"(NAME_simulate_{law}); use another law with a MuJoCo plant")
    if not scenario.plant.is_model:
        raise CtcgenError(f"{scenario.source}: the scenario's plant: and --plant-mujoco both "
                          "say what the plant is; keep one")
    plant = load_plant(model, kernel.joint_names)
    m, d = plant.model, plant.data
    m.opt.timestep = scenario.dt
    # the law is the only actuation: MuJoCo's actuators off (a position actuator acts at
    # zero control too)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    nq, n = kernel.nq, scenario.n_steps
    q_ref, qd_ref, qdd_ref = scenario.reference(nq)
    dist = scenario.disturbance(nq)
    gains = scenario_gains(kernel, scenario)
    constants = robust_constants(kernel, scenario, law)
    function, names = _law_call(law)
    limit = np.array([j["effort"] if j["effort"] is not None else np.inf
                      for j in kernel.manifest["joints"]])
    t = scenario.dt * np.arange(n + 1)
    q, qd, u, qdd = (np.empty((n + 1, nq)) for _ in range(4))
    # the law bound once to buffers (one cffi call per control period, kernel.bind)
    buf = {a: np.zeros(nq) for a in ("q", "qd", "q_ref", "qd_ref", "qdd_ref")}
    law_now = kernel.bind(function, *(gains if a == "g" else constants if a == "r" else buf[a]
                                      for a in names))
    mujoco.mj_resetData(m, d)
    d.qpos[plant.qpos] = scenario.q0
    d.qvel[plant.dof] = scenario.qd0
    mujoco.mj_forward(m, d)
    every = max(scenario.control_every, 1)
    start = time.perf_counter()
    held = np.zeros(nq)
    applied = np.zeros(m.nv)
    bar = None
    for k in range(n + 1):
        if k and k % CHECK_EVERY == 0:
            _check(plant, q, qd, t, k - CHECK_EVERY, k, bar)
            if bar is not None:
                bar.update(CHECK_EVERY)
            elif progress and (time.perf_counter() - start) * n / k > PROGRESS_AFTER:
                bar = _progress_bar(n, k)
        np.take(d.qpos, plant.qpos, out=q[k])
        np.take(d.qvel, plant.dof, out=qd[k])
        if k % every == 0:
            buf["q"][:], buf["qd"][:] = q[k], qd[k]
            buf["q_ref"][:], buf["qd_ref"][:], buf["qdd_ref"][:] = \
                q_ref[k], qd_ref[k], qdd_ref[k]
            held = law_now()
            if scenario.saturation:
                held = np.clip(held, -limit, limit)
        u[k] = held
        applied[plant.dof] = held + dist[k]
        d.qfrc_applied[:] = applied
        if k == n:
            mujoco.mj_forward(m, d)  # qacc at the last sample, without a step
            np.take(d.qacc, plant.dof, out=qdd[k])
            break
        mujoco.mj_step(m, d)
        np.take(d.qacc, plant.dof, out=qdd[k])  # of the step just taken: at sample k
    _check(plant, q, qd, t, n - n % CHECK_EVERY, n + 1, bar)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - start
    # the summary says whose integrator ran
    scenario = dataclasses.replace(scenario, integrator=f"MuJoCo {plant.integrator}")
    result = SimulationResult(t, q, qd, u, q_ref, qd_ref, qdd_ref, dist, kernel.joint_names,
                              scenario, wall_time=wall, qdd=qdd, law=law, gains=gains,
                              robust=constants, plant=f"MuJoCo {os.path.basename(plant.path)}")
    return with_summary(result, _with_settling_time(kernel.manifest, scenario))


def _law_call(law: str) -> tuple[str, list[str]]:
    """The Kernel method that evaluates ``law`` and the names of its inputs, in order
    (``g``: the gains, ``r``: the robust constants, then the state and the reference), as
    :meth:`Kernel.bind` takes them."""
    from ..control.laws import LAWS

    (unit,) = [x for x in LAWS if x.name == law]
    names = [a.strip().lstrip("&").removeprefix("opt->") for a in unit.call.split(",")]
    return unit.function, [{"robust": "r"}.get(a, a) for a in names if a != "u"]


def _check(plant: MujocoPlant, q: np.ndarray, qd: np.ndarray, t: np.ndarray, lo: int,
           hi: int, bar: Any) -> None:
    """Samples lo to hi - 1 finite and within SIM_BOUND, and MuJoCo not reset by its own
    instability check (a bad qacc: it would restart from the initial state silently);
    else the bar closed and the divergence reported."""
    import mujoco

    bad = ~(np.isfinite(q[lo:hi]) & np.isfinite(qd[lo:hi]) & (np.abs(q[lo:hi]) <= SIM_BOUND)
            & (np.abs(qd[lo:hi]) <= SIM_BOUND)).all(axis=1)
    reset = plant.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    if bad.any() or reset:
        if bar is not None:
            bar.close()
        when = t[lo + int(np.argmax(bad))] if bad.any() else t[hi - 1]
        raise CtcgenError(f"simulate --plant-mujoco: the MuJoCo plant's state diverged at "
                          f"t = {when:.4g} s; shorten dt or check the model")
