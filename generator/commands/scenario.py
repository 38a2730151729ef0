"""Simulation scenarios (YAML) and reference trajectories.

A scenario says how to run a closed loop: horizon, integrator step, control
rate, initial state, a reference per joint, disturbances, effort saturation and
a plant that may differ from the controller's model::

    robot: pendulum.yaml            # optional; relative to this file
    horizon: 10.0                   # s
    dt: 0.001                       # integrator step [s]
    control_rate: 1000              # Hz (a whole number of steps), or continuous
    integrator: auto                # auto (default) | rk4 | semi_implicit_euler | implicit
    controller: {settling_time: 0.5}  # s: one value, a list (one per joint) or {joint: value}
    # controller: {law: robust, boundary_layer: 0.01}  # computed_torque (default) | robust
    # controller: {law: pd_gravity}  # | pd_gravity | feedforward (docs/control.md)
    # controller: {law: adaptive, adaptation: 0.5, leakage: 0}  # | adaptive (docs/control.md)
    initial: {q: [0.0], qd: [0.0]}
    reference:
      - joint: hinge                # omit to apply to every joint
        steps: [{t: 1.0, q: pi}, {t: 7.0, q: 0}]
      # or  quintic: {t0: 0, t1: 2, q0: 0, q1: 1}
      # or  sinusoid: {amplitude: 0.5, frequency: 0.5, offset: 0, phase: 0}
      # or  constant: 0.3
      # or  fourier: {period: 4.0, offset: 0.1, a: [0.5, -0.2], b: [0.1, 0.3]}
    disturbances:
      - {joint: hinge, start: 4.0, end: 4.2, effort: 10.0}
    saturation: false               # clamp u to the joints' effort limits
    plant:                          # what is simulated, if not the controller's model
      description: other.yaml       # a second description (same joints), and/or overrides:
      links: {rod: {mass_scale: 1.2}}            # mass and inertia times 1.2
      joints: {hinge: {viscous: 0.3, coulomb: 0.2}}

Joints without a reference hold their initial position. Steps follow the note:
q_ref jumps, qd_ref = qdd_ref = 0.

``fourier`` is the finite Fourier series of excitation trajectories (Swevers et al.,
1997), with w_f = 2 pi / period and L = len(a) = len(b) harmonics::

    q_ref(t)   = offset + sum_l a_l / (w_f l) sin(w_f l t) - b_l / (w_f l) cos(w_f l t)
    qd_ref(t)  = sum_l a_l cos(w_f l t) + b_l sin(w_f l t)
    qdd_ref(t) = sum_l w_f l (b_l cos(w_f l t) - a_l sin(w_f l t))

(a and b in units of q per s; ``ctcgen excite`` writes them, with ``initial:`` on the
trajectory, q0 = q_ref(0) and qd0 = qd_ref(0)).
"""
from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from ..control import laws as control_laws
from ..core import codes
from ..core.errors import DescriptionError, Problem
from ..description.nodes import FieldReader, Node, compose_document, read_text
from ..description.robot import Link, RobotDescription

#: ``auto`` picks rk4 or implicit from the model (see
# ctcgen.control.rates.Damping.choose_integrator).
INTEGRATORS = ("auto", *(i.name for i in codes.INTEGRATORS))
#: The control laws a scenario may name (``controller: {law: ...}``; ``--law``).
LAWS = tuple(law.name for law in control_laws.LAWS)
MAX_SAMPLES = 50_000_000
#: Without a scenario file (and for ``check``): integrator step [s] and control period [steps].
DEFAULT_DT = 1e-3
DEFAULT_CONTROL_EVERY = 1


@dataclass(frozen=True)
class Trajectory:
    """One joint's reference: ``kind`` in steps | quintic | sinusoid | constant | fourier."""

    joint: int
    kind: str
    params: dict[str, Any]

    def sample(self, t: np.ndarray, q_initial: float) -> tuple[np.ndarray, ...]:
        """q_ref, qd_ref, qdd_ref at times ``t``."""
        p = self.params
        zero = np.zeros_like(t)
        if self.kind == "constant":
            return np.full_like(t, p["value"]), zero, zero
        if self.kind == "steps":
            q = np.full_like(t, p.get("initial", q_initial))
            for time, value in p["steps"]:
                q[t >= time - 1e-12] = value
            return q, zero, zero.copy()
        if self.kind == "quintic":
            t0, t1 = p["t0"], p["t1"]
            q0 = p.get("q0", q_initial)
            dq, T = p["q1"] - q0, t1 - t0
            s = np.clip((t - t0) / T, 0.0, 1.0)
            inside = (t > t0) & (t < t1)
            pos = q0 + dq * (10 * s**3 - 15 * s**4 + 6 * s**5)
            vel = np.where(inside, dq * (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0.0)
            acc = np.where(inside, dq * (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0.0)
            return pos, vel, acc
        if self.kind == "sinusoid":
            w = 2 * math.pi * p["frequency"]
            arg = w * t + p.get("phase", 0.0)
            a = p["amplitude"]
            return (p.get("offset", 0.0) + a * np.sin(arg), a * w * np.cos(arg),
                    -a * w * w * np.sin(arg))
        if self.kind == "fourier":
            return fourier_series(t, p["period"], p.get("offset", 0.0), p["a"], p["b"])
        raise AssertionError(self.kind)

    def events(self, q_initial: float) -> list[tuple[float, float, float]]:
        """Steps as (time, value before, value after); other kinds have none."""
        if self.kind != "steps":
            return []
        out, before = [], self.params.get("initial", q_initial)
        for time, value in self.params["steps"]:
            out.append((time, before, value))
            before = value
        return out


def fourier_series(t: np.ndarray, period: float, offset: float, a: Sequence[float],
                   b: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd of the finite Fourier series (Swevers et al.) at times ``t``:
    q = offset + sum_l a_l/(w l) sin(w l t) - b_l/(w l) cos(w l t), w = 2 pi/period,
    l = 1..L; ``a``, ``b`` of length L (units of q per s)."""
    t = np.asarray(t, dtype=float)
    w = 2 * math.pi / period
    wl = w * np.arange(1, len(a) + 1)
    arg = np.multiply.outer(t, wl)  # (..., L)
    sin, cos = np.sin(arg), np.cos(arg)
    a_, b_ = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    q = offset + (sin * (a_ / wl) - cos * (b_ / wl)).sum(axis=-1)
    qd = (cos * a_ + sin * b_).sum(axis=-1)
    qdd = (cos * (b_ * wl) - sin * (a_ * wl)).sum(axis=-1)
    return q, qd, qdd


@dataclass(frozen=True)
class Disturbance:
    """An external effort on one joint over [start, end) [s]."""

    joint: int
    start: float
    end: float
    effort: float


class FrictionOverride(TypedDict, total=False):
    """A joint's friction in the plant, where it differs from the description's."""

    viscous: float
    coulomb: float


@dataclass(frozen=True)
class PlantSpec:
    """How the simulated plant differs from the controller's model."""

    description: str | None = None
    mass_scale: dict[str, float] = field(default_factory=dict)
    friction: dict[str, FrictionOverride] = field(default_factory=dict)

    @property
    def is_model(self) -> bool:
        return self.description is None and not self.mass_scale and not self.friction


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; times in s, joint indices in the robot's q order."""

    horizon: float
    dt: float
    control_every: int  # steps per control update; 0 = continuous
    integrator: str
    q0: tuple[float, ...]
    qd0: tuple[float, ...]
    trajectories: tuple[Trajectory, ...]
    disturbances: tuple[Disturbance, ...]
    saturation: bool
    plant: PlantSpec
    source: str = "<default>"
    robot: str | None = None
    #: per joint [s], from the scenario's ``controller: {settling_time: ...}``; None: the
    #: description's (the kernel's default gains)
    settling_time: tuple[float, ...] | None = None
    #: the control law (``controller: {law: ...}``, one of :data:`LAWS`)
    law: str = "computed_torque"
    #: the robust law's epsilon (``controller: {boundary_layer: ...}``); None: the build's
    boundary_layer: float | None = None
    #: the adaptive law's rate factor, from ``controller: {adaptation: ...}``; None: the
    #: default (:data:`ctcgen.control.adaptive.ADAPTATION`)
    adaptation: float | None = None
    #: the adaptive law's leak factor (e-modification), from ``controller: {leakage:
    #: ...}``; None: the default (:data:`ctcgen.control.adaptive.LEAKAGE`)
    leakage: float | None = None
    #: what the adaptive law's Gamma is scaled on, from ``controller: {gamma: ...}``: the
    #: build's sampled states (``states``, the default, ``NAME_default_adaptive``'s) or
    #: this scenario's reference (``reference``: :func:`ctcgen.control.adaptive.along_reference`)
    gamma: str = "states"

    @property
    def control_rate(self) -> float | None:
        """Hz; None for continuous control."""
        return None if self.control_every == 0 else 1.0 / (self.control_every * self.dt)

    @property
    def n_steps(self) -> int:
        return round(self.horizon / self.dt)

    def times(self) -> np.ndarray:
        return np.arange(self.n_steps + 1) * self.dt

    def reference(self, nq: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_ref, qd_ref, qdd_ref sampled at every step: shape (n_steps + 1, nq)."""
        t = self.times()
        q = np.tile(np.array(self.q0, dtype=float), (t.size, 1))
        qd, qdd = np.zeros_like(q), np.zeros_like(q)
        for tr in self.trajectories:
            q[:, tr.joint], qd[:, tr.joint], qdd[:, tr.joint] = tr.sample(t, self.q0[tr.joint])
        return q, qd, qdd

    def disturbance(self, nq: int) -> np.ndarray:
        """External efforts per step, shape (n_steps + 1, nq) (the last row is unused)."""
        t = self.times()
        d = np.zeros((t.size, nq))
        for dist in self.disturbances:
            on = (t >= dist.start - 1e-12) & (t < dist.end - 1e-12)
            d[on, dist.joint] += dist.effort
        return d


#: The default scenario's step on each joint [rad or m].
DEFAULT_STEP = 0.5


def default_scenario(desc: RobotDescription) -> Scenario:
    """Without a scenario file: each joint steps by 0.5 (rad or m) at t = 0.5 s, up where
    its limits leave room, else down; a joint whose range is narrower steps to halfway
    towards its farther limit. Simulated for 0.5 s + 2 settling times."""
    q0 = tuple(0.0 if not math.isfinite(j.lower) or j.lower <= 0 <= j.upper
               else (j.lower + j.upper) / 2 for j in desc.actuated)
    steps = []
    for j, start in zip(desc.actuated, q0):
        up, down = j.upper - start, start - j.lower  # room either way (inf without limits)
        if up >= DEFAULT_STEP:
            target = start + DEFAULT_STEP
        elif down >= DEFAULT_STEP:
            target = start - DEFAULT_STEP
        else:
            target = start + up / 2 if up >= down else start - down / 2
        steps.append(Trajectory(j.index, "steps", {"steps": [(0.5, target)]}))
    horizon = 0.5 + 2 * max(desc.controller.settling_time)
    return Scenario(horizon=horizon, dt=DEFAULT_DT, control_every=DEFAULT_CONTROL_EVERY,
                    integrator="auto", q0=q0,
                    qd0=(0.0,) * desc.nq, trajectories=tuple(steps), disturbances=(),
                    saturation=False, plant=PlantSpec())


def load_scenario(path: str | os.PathLike[str], desc: RobotDescription) -> Scenario:
    """Read and validate a scenario file for robot ``desc``; every problem is reported."""
    text, shown = read_text(path)
    r = FieldReader(shown)
    root = compose_document(text, shown, r, "write a scenario, see examples/pendulum_scenario.yaml")
    scenario = _build(r, root, desc, shown, Path(path).parent)
    if r.problems or scenario is None:
        raise DescriptionError(r.problems)
    return scenario


def _joint_index(r: FieldReader, node: Node, where: str, desc: RobotDescription) -> int | None:
    import difflib

    if not isinstance(node.value, str):
        r.error(node, where, f"expected a joint name, got a {node.kind}",
                f"write one of {', '.join(desc.joint_names)}")
        return None
    if node.value not in desc.joint_names:
        close = difflib.get_close_matches(node.value, desc.joint_names, n=1)
        r.error(node, where, f"unknown joint {node.value!r}",
                f"did you mean {close[0]!r}?" if close else
                f"write one of {', '.join(desc.joint_names)}")
        return None
    return desc.joint_names.index(node.value)


def _vector(r: FieldReader, node: Node, where: str, n: int) -> tuple[float, ...] | None:
    if not isinstance(node.value, list) or len(node.value) != n:
        r.error(node, where, f"expected a list of {n} numbers (one per joint)",
                f"write e.g. [{', '.join(['0.0'] * n)}]")
        return None
    values = [r.number(v, f"{where}[{i}]") for i, v in enumerate(node.value)]
    return None if any(v is None for v in values) else tuple(values)  # type: ignore[arg-type]


def _build(r: FieldReader, root: Node, desc: RobotDescription, path: str,
           base: Path) -> Scenario | None:
    keys = {"robot": False, "horizon": True, "dt": False, "control_rate": False,
            "integrator": False, "initial": False, "reference": False, "disturbances": False,
            "saturation": False, "plant": False, "controller": False}
    if not r.mapping(root, "", keys, "horizon: 5.0"):
        return None
    d: dict[str, Node] = root.value
    n = desc.nq
    horizon = r.number(d["horizon"], "horizon", minimum=0.0, strict_min=True, example="5.0") \
        if "horizon" in d else None
    dt = r.number(d["dt"], "dt", minimum=0.0, strict_min=True, example="0.001") \
        if "dt" in d else DEFAULT_DT
    robot = None
    if "robot" in d:
        if isinstance(d["robot"].value, str):
            robot = str(base / d["robot"].value)
        else:
            r.error(d["robot"], "robot", "expected a file name", "write robot: pendulum.yaml")

    control_every: int | None = DEFAULT_CONTROL_EVERY
    if "control_rate" in d and dt is not None:
        node = d["control_rate"]
        if node.value == "continuous":
            control_every = 0
        else:
            rate = r.number(node, "control_rate", minimum=0.0, strict_min=True, example="1000")
            control_every = None
            if rate is not None:
                steps = 1.0 / (rate * dt)
                if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
                    r.error(node, "control_rate",
                            f"a control period of 1/{rate:g} s is not a whole number of "
                            f"integrator steps of {dt:g} s",
                            f"choose a rate such that 1/(rate*dt) is an integer, e.g. {1 / dt:g}")
                else:
                    control_every = round(steps)

    integrator = "auto"
    if "integrator" in d:
        node = d["integrator"]
        if node.value in INTEGRATORS:
            integrator = node.value
        else:
            r.error(node, "integrator", f"unknown integrator {node.value!r}",
                    f"write one of {', '.join(INTEGRATORS)}")

    q0: tuple[float, ...] | None = (0.0,) * n
    qd0: tuple[float, ...] | None = (0.0,) * n
    if "initial" in d:
        node = d["initial"]
        if r.mapping(node, "initial", {"q": False, "qd": False}, "{q: [0.0], qd: [0.0]}"):
            if "q" in node.value:
                q0 = _vector(r, node.value["q"], "initial.q", n)
            if "qd" in node.value:
                qd0 = _vector(r, node.value["qd"], "initial.qd", n)

    trajectories = _trajectories(r, d.get("reference"), desc)
    disturbances = _disturbances(r, d.get("disturbances"), desc)

    saturation = False
    if "saturation" in d:
        node = d["saturation"]
        if isinstance(node.value, str) and node.value.lower() in ("true", "false", "yes", "no",
                                                                 "on", "off"):
            saturation = node.value.lower() in ("true", "yes", "on")
        else:
            r.error(node, "saturation", "expected true or false", "write saturation: true")

    plant = _plant(r, d.get("plant"), desc, base)
    settling_time, law, boundary_layer, controller_ok = _controller(r, d.get("controller"), desc)
    adaptation, adaptation_ok = _adaptation(r, d.get("controller"), "adaptation", "0.5")
    leakage, leakage_ok = _adaptation(r, d.get("controller"), "leakage", "2")
    gamma, gamma_ok = _gamma(r, d.get("controller"))
    controller_ok = controller_ok and adaptation_ok and leakage_ok and gamma_ok
    if None in (horizon, dt, control_every, q0, qd0, trajectories, disturbances, plant) \
            or not controller_ok:
        return None
    assert horizon is not None and dt is not None
    steps = horizon / dt
    if steps * n > MAX_SAMPLES:
        r.error(d["horizon"], "horizon", f"{steps:.3g} steps of {n} joints is too many to log",
                "shorten the horizon or increase dt")
        return None
    if abs(steps - round(steps)) > 1e-6 * max(steps, 1.0):
        r.error(d["horizon"], "horizon", f"horizon {horizon:g} s is not a whole number of "
                                         f"steps of {dt:g} s", "make horizon a multiple of dt")
        return None
    return Scenario(horizon=horizon, dt=dt, control_every=control_every,  # type: ignore[arg-type]
                    integrator=integrator, q0=q0, qd0=qd0,  # type: ignore[arg-type]
                    trajectories=trajectories, disturbances=disturbances,  # type: ignore[arg-type]
                    saturation=saturation, plant=plant, source=path,  # type: ignore[arg-type]
                    robot=robot, settling_time=settling_time, law=law,
                    boundary_layer=boundary_layer, adaptation=adaptation, leakage=leakage,
                    gamma=gamma)


def law_problem(name: str) -> str | None:
    """Why ``name`` is not a control law (one line naming the laws), or None."""
    if name in LAWS:
        return None
    import difflib

    close = difflib.get_close_matches(name, LAWS, n=1)
    return (f"unknown control law {name!r}" + (f" (did you mean {close[0]!r}?)" if close else "")
            + f"; the laws are {', '.join(LAWS)}")


def _controller(r: FieldReader, node: Node | None, desc: RobotDescription
                ) -> tuple[tuple[float, ...] | None, str, float | None, bool]:
    """``controller: {settling_time: ..., law: ..., boundary_layer: ...}``: (per-joint
    settling times or None, the law, epsilon or None, valid)."""
    law, layer = "computed_torque", None
    if node is None:
        return None, law, layer, True
    if not r.mapping(node, "controller", {"settling_time": False, "law": False,
                                          "boundary_layer": False, "adaptation": False,
                                          "leakage": False, "gamma": False},
                     "controller: {settling_time: 0.5, law: robust}"):
        return None, law, layer, False
    ok = True
    if "law" in node.value:
        item = node.value["law"]
        problem = law_problem(item.value) if isinstance(item.value, str) else \
            f"expected a law's name, got a {item.kind}; the laws are {', '.join(LAWS)}"
        if problem is None:
            law = item.value
        else:
            r.error(item, "controller.law", problem, f"write e.g. law: {LAWS[-1]}")
            ok = False
    if "boundary_layer" in node.value:
        layer = r.number(node.value["boundary_layer"], "controller.boundary_layer",
                         minimum=0.0, strict_min=True, example="0.01")
        ok &= layer is not None
    if "settling_time" not in node.value:
        return None, law, layer, ok
    times, ts_ok = _settling_times(r, node.value["settling_time"], desc)
    return times, law, layer, ok and ts_ok


def _settling_times(r: FieldReader, ts: Node, desc: RobotDescription
                    ) -> tuple[tuple[float, ...] | None, bool]:
    """``controller.settling_time``: (per-joint settling times, valid)."""
    n = desc.nq
    where = "controller.settling_time"
    if isinstance(ts.value, list):
        if len(ts.value) != n:
            r.error(ts, where, f"expected one value or {n} (one per actuated joint), got "
                               f"{len(ts.value)}", f"write settling_time: 1.0 or a list of {n} "
                                                   "values")
            return None, False
        values: list[float | None] = [
            r.number(v, f"{where}[{i}]", minimum=0.0, strict_min=True, example="1.0")
            for i, v in enumerate(ts.value)]
    elif isinstance(ts.value, dict):
        values = list(desc.controller.settling_time)
        for name, item in ts.value.items():
            if name not in desc.joint_names:
                import difflib

                close = difflib.get_close_matches(name, desc.joint_names, n=1)
                r.error(ts.key_pos[name], f"{where}.{name}", f"unknown joint {name!r}",
                        f"did you mean {close[0]!r}?" if close else
                        f"write one of {', '.join(desc.joint_names)}")
                values.append(None)
                continue
            values[desc.joint_names.index(name)] = r.number(
                item, f"{where}.{name}", minimum=0.0, strict_min=True, example="1.0")
    else:
        v = r.number(ts, where, minimum=0.0, strict_min=True, example="1.0")
        values = [v] * n
    times = [v for v in values if v is not None]
    if len(times) < len(values):
        return None, False
    from ..control.gains import gains

    try:
        with np.errstate(over="ignore"):  # an overflow is reported below
            g = gains(np.asarray(times, dtype=float), desc.controller.threshold)
    except ValueError:
        g = None
    if g is None or not (np.all(np.isfinite(g.kp)) and np.all(np.isfinite(g.kv))):
        r.error(ts, where, "the gains of these settling times are not finite numbers",
                "write settling times of a millisecond or more")
        return None, False
    return tuple(float(v) for v in times), True


def _adaptation(r: FieldReader, node: Node | None, key: str,
                example: str) -> tuple[float | None, bool]:
    """``controller: {adaptation: ...}`` or ``{leakage: ...}`` (the adaptive law's rate
    and leak factors, each >= 0): (the value or None, valid). The mapping itself is
    checked by :func:`_controller`."""
    if node is None or not isinstance(node.value, dict) or key not in node.value:
        return None, True
    value = r.number(node.value[key], f"controller.{key}", minimum=0.0, example=example)
    return value, value is not None


#: The scalings of the adaptive law's Gamma a scenario may name (``controller: {gamma:}``).
GAMMA_SCALINGS = ("states", "reference")


def _gamma(r: FieldReader, node: Node | None) -> tuple[str, bool]:
    """``controller: {gamma: states | reference}``: (the scaling, valid)."""
    if node is None or not isinstance(node.value, dict) or "gamma" not in node.value:
        return GAMMA_SCALINGS[0], True
    item = node.value["gamma"]
    if isinstance(item.value, str) and item.value in GAMMA_SCALINGS:
        return item.value, True
    got = repr(item.value) if isinstance(item.value, str) else f"a {item.kind}"
    r.error(item, "controller.gamma", f"expected {' or '.join(GAMMA_SCALINGS)}, got {got}",
            "write gamma: reference (scaled on this scenario's reference) or gamma: states")
    return GAMMA_SCALINGS[0], False


def _trajectories(r: FieldReader, node: Node | None,
                  desc: RobotDescription) -> tuple[Trajectory, ...] | None:
    if node is None:
        return ()
    if not isinstance(node.value, list):
        r.error(node, "reference", "expected a list of per-joint references",
                "write e.g. reference: [{joint: hinge, steps: [{t: 1.0, q: pi}]}]")
        return None
    kinds = ("steps", "quintic", "sinusoid", "constant", "fourier")
    out: list[Trajectory] = []
    ok = True
    for i, item in enumerate(node.value):
        where = f"reference[{i}]"
        if not r.mapping(item, where, {"joint": False, "initial": False,
                                       **dict.fromkeys(kinds, False)},
                         "{joint: hinge, steps: [{t: 1.0, q: pi}]}"):
            ok = False
            continue
        v = item.value
        given = [k for k in kinds if k in v]
        if len(given) != 1:
            r.error(item, where, "give exactly one of " + ", ".join(kinds),
                    "write e.g. steps: [{t: 1.0, q: pi}]")
            ok = False
            continue
        kind = given[0]
        if "joint" in v:
            idx = _joint_index(r, v["joint"], f"{where}.joint", desc)
            joints = [] if idx is None else [idx]
            ok &= idx is not None
        else:
            joints = list(range(desc.nq))
        params = _trajectory_params(r, v[kind], f"{where}.{kind}", kind)
        if "initial" in v:
            init = r.number(v["initial"], f"{where}.initial")
            if init is None or kind != "steps":
                if kind != "steps":
                    r.error(v["initial"], f"{where}.initial", "initial is only for steps",
                            "remove it, or give q0 in quintic")
                ok = False
            elif params is not None:
                params["initial"] = init
        if params is None:
            ok = False
            continue
        out.extend(Trajectory(j, kind, params) for j in joints)
    return tuple(out) if ok else None


def _trajectory_params(r: FieldReader, node: Node, where: str, kind: str) -> dict[str, Any] | None:
    if kind == "constant":
        value = r.number(node, where)
        return None if value is None else {"value": value}
    if kind == "steps":
        if not isinstance(node.value, list) or not node.value:
            r.error(node, where, "expected a list of {t, q} steps", "write [{t: 1.0, q: pi}]")
            return None
        steps: list[tuple[float, float]] = []
        for i, s in enumerate(node.value):
            if not r.mapping(s, f"{where}[{i}]", {"t": True, "q": True}, "{t: 1.0, q: pi}"):
                return None
            if "t" not in s.value or "q" not in s.value:
                return None
            t = r.number(s.value["t"], f"{where}[{i}].t", minimum=0.0)
            q = r.number(s.value["q"], f"{where}[{i}].q")
            if t is None or q is None:
                return None
            if steps and t <= steps[-1][0]:
                r.error(s.value["t"], f"{where}[{i}].t", "step times must increase",
                        f"write a time after {steps[-1][0]:g}")
                return None
            steps.append((t, q))
        return {"steps": steps}
    if kind == "fourier":
        return _fourier_params(r, node, where)
    spec = {"quintic": {"t0": True, "t1": True, "q0": False, "q1": True},
            "sinusoid": {"amplitude": True, "frequency": True, "offset": False,
                         "phase": False}}[kind]
    if not r.mapping(node, where, spec, "{t0: 0, t1: 2, q1: 1}" if kind == "quintic" else
                     "{amplitude: 0.5, frequency: 0.5}"):
        return None
    params: dict[str, Any] = {}
    for key in spec:
        if key in node.value:
            value = r.number(node.value[key], f"{where}.{key}")
            if value is None:
                return None
            params[key] = value
    if any(req and key not in params for key, req in spec.items()):
        return None
    if kind == "quintic" and not params["t1"] > params["t0"]:
        r.error(node, where, "t1 must be after t0", "write e.g. {t0: 0, t1: 2, q1: 1}")
        return None
    return params


def _fourier_params(r: FieldReader, node: Node, where: str) -> dict[str, Any] | None:
    """``fourier: {period: T, offset: q, a: [...], b: [...]}``: T > 0, a and b lists of
    numbers of one length (at least 1)."""
    example = "{period: 4.0, offset: 0, a: [0.5, 0.1], b: [0.2, -0.1]}"
    spec = {"period": True, "offset": False, "a": True, "b": True}
    if not r.mapping(node, where, spec, example):
        return None
    v = node.value
    if any(key not in v for key, req in spec.items() if req):
        return None
    period = r.number(v["period"], f"{where}.period", minimum=0.0, strict_min=True,
                      example="4.0")
    offset = r.number(v["offset"], f"{where}.offset") if "offset" in v else 0.0
    coefficients: dict[str, list[float]] = {}
    for key in ("a", "b"):
        item = v[key]
        if not isinstance(item.value, list) or not item.value:
            r.error(item, f"{where}.{key}", f"expected a list of numbers (one per harmonic), "
                                            f"got a {item.kind}", f"write {key}: [0.5, 0.1]")
            continue
        values = [r.number(x, f"{where}.{key}[{i}]") for i, x in enumerate(item.value)]
        if all(x is not None for x in values):
            coefficients[key] = [float(x) for x in values]  # type: ignore[arg-type]
    if period is None or offset is None or len(coefficients) < 2:
        return None
    if len(coefficients["a"]) != len(coefficients["b"]):
        r.error(v["b"], f"{where}.b", f"a has {len(coefficients['a'])} harmonics and b "
                                      f"{len(coefficients['b'])}; they must have one length",
                "give a and b one coefficient per harmonic each")
        return None
    return {"period": period, "offset": offset, **coefficients}


def _disturbances(r: FieldReader, node: Node | None,
                  desc: RobotDescription) -> tuple[Disturbance, ...] | None:
    if node is None:
        return ()
    if not isinstance(node.value, list):
        r.error(node, "disturbances", "expected a list", "write [{joint: hinge, start: 2, "
                                                         "end: 2.1, effort: 5}]")
        return None
    out = []
    for i, item in enumerate(node.value):
        where = f"disturbances[{i}]"
        if not r.mapping(item, where, {"joint": True, "start": True, "end": True, "effort": True},
                         "{joint: hinge, start: 2, end: 2.1, effort: 5}"):
            return None
        v = item.value
        if not all(k in v for k in ("joint", "start", "end", "effort")):
            return None
        j = _joint_index(r, v["joint"], f"{where}.joint", desc)
        start = r.number(v["start"], f"{where}.start", minimum=0.0)
        end = r.number(v["end"], f"{where}.end", minimum=0.0)
        effort = r.number(v["effort"], f"{where}.effort")
        if None in (j, start, end, effort):
            return None
        if not end > start:  # type: ignore[operator]
            r.error(v["end"], f"{where}.end", "end must be after start",
                    "write an end time after start")
            return None
        out.append(Disturbance(j, start, end, effort))  # type: ignore[arg-type]
    return tuple(out)


def _plant(r: FieldReader, node: Node | None, desc: RobotDescription,
           base: Path) -> PlantSpec | None:
    if node is None:
        return PlantSpec()
    if not r.mapping(node, "plant", {"description": False, "links": False, "joints": False},
                     "{links: {rod: {mass_scale: 1.2}}}"):
        return None
    v = node.value
    description = None
    if "description" in v:
        if isinstance(v["description"].value, str):
            description = str(base / v["description"].value)
        else:
            r.error(v["description"], "plant.description", "expected a file name",
                    "write description: other.yaml")
            return None
    mass_scale: dict[str, float] = {}
    link_names = [lk.name for lk in desc.links]
    if "links" in v:
        entries = _named_entries(r, v["links"], "plant.links", "link", link_names,
                                 {"mass_scale": True}, "{rod: {mass_scale: 1.2}}",
                                 "{mass_scale: 1.2}")
        for entry in entries:
            if entry is None:
                return None
            name, where, item = entry
            if "mass_scale" not in item.value:
                return None
            scale = r.number(item.value["mass_scale"], f"{where}.mass_scale", minimum=0.0,
                             strict_min=True, example="1.2")
            if scale is None:
                return None
            mass_scale[name] = scale
    friction: dict[str, FrictionOverride] = {}
    if "joints" in v:
        entries = _named_entries(r, v["joints"], "plant.joints", "joint", desc.joint_names,
                                 {"viscous": False, "coulomb": False},
                                 "{hinge: {viscous: 0.3}}", "{viscous: 0.3, coulomb: 0.1}")
        for entry in entries:
            if entry is None:
                return None
            name, where, item = entry
            values: FrictionOverride = {}
            for key, sub in item.value.items():
                value = r.number(sub, f"{where}.{key}", minimum=0.0)
                if value is None:
                    return None
                if key == "viscous":
                    values["viscous"] = value
                elif key == "coulomb":
                    values["coulomb"] = value
                # (another key is reported by r.mapping, and the scenario is refused)
            friction[name] = values
    return PlantSpec(description, mass_scale, friction)


def _named_entries(r: FieldReader, node: Node, where: str, kind: str,
                   known: Sequence[str], keys: dict[str, bool], example: str,
                   item_example: str) -> Iterator[tuple[str, str, Node] | None]:
    """(name, place, mapping) of each entry of the mapping ``node`` (``where``) from names
    of ``known`` (links or joints: ``kind``) to mappings with ``keys``, one at a time (so
    that the caller's checks of an entry come before the next entry's); None, after the
    error is reported, for the first that is not."""
    if not isinstance(node.value, dict):
        r.error(node, where, f"expected a mapping of {kind} names", f"write {example}")
        yield None
        return
    for name, item in node.value.items():
        place = f"{where}.{name}"
        if name not in known:
            r.error(node.key_pos[name], place, f"unknown {kind} {name!r}",
                    f"write one of {', '.join(known)}")
            yield None
            return
        if not r.mapping(item, place, keys, item_example):
            yield None
            return
        yield name, place, item


def plant_description(desc: RobotDescription, spec: PlantSpec,
                      other: RobotDescription | None = None) -> RobotDescription:
    """The plant's description: ``other`` (or ``desc``) with the overrides applied,
    renamed ``NAME_plant`` so its kernel never collides with the controller's."""
    import dataclasses

    base = other or desc
    if base.joint_names != desc.joint_names:
        raise DescriptionError([Problem(base.source, 1, 1, "joints",
                                        f"the plant's joints {list(base.joint_names)} differ "
                                        f"from the controller's {list(desc.joint_names)}",
                                        "describe the same joints in the same order")])

    def scaled(lk: Link) -> Link:
        scale = spec.mass_scale.get(lk.name, 1.0)
        ixx, iyy, izz, ixy, ixz, iyz = lk.inertia
        return dataclasses.replace(lk, mass=lk.mass * scale,
                                   inertia=(ixx * scale, iyy * scale, izz * scale,
                                            ixy * scale, ixz * scale, iyz * scale))

    links = tuple(scaled(lk) for lk in base.links)
    joints = tuple(dataclasses.replace(j, **spec.friction.get(j.name, {})) for j in base.joints)
    return dataclasses.replace(base, name=f"{desc.name}_plant", links=links, joints=joints,
                               source=f"plant of {desc.source}",
                               expanded=None)  # not the URDF of this plant
