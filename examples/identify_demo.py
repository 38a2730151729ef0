"""Identification end to end, through the commands a user runs (docs/identification.md).

The description is examples/arm3.yaml without friction and armature (what a CAD export
gives). The "true" robot differs from it: masses x1.2 / x0.8 (alternating by link), COMs
moved by (1, -0.6, 0.8) cm, and the example's friction and armature, increased (viscous
x1.5 + 0.1, Coulomb x2 + 0.05, armature x1.3 + 0.005). Both are written as YAML, then:

1. ``ctcgen excite arm3.yaml -o excite.yaml``: the excitation trajectory;
2. ``log.yaml``: excite.yaml with ``plant: {description: arm3_true.yaml}`` appended;
3. ``ctcgen simulate arm3.yaml -s log.yaml --csv log.csv``: the description's
   computed-torque law drives the true robot along it (RK4, 1 kHz zero-order hold); the
   CSV holds t, q, qd, the plant's qdd and u;
4. exact: ``ctcgen identify arm3.yaml --data log.csv -o exact.yaml --no-consistent``; its
   base parameters (the description's base map of its pi) against the true robot's;
5. noisy: q + N(0, Q_NOISE) [rad or m], u + N(0, U_NOISE of each joint's effort RMS),
   qd and qdd dropped (the filters estimate them), ``ctcgen identify arm3.yaml --data
   noisy.csv -o identified.yaml --report report.md --plot fit.png`` (the consistent fit),
   ``ctcgen build identified.yaml``;
6. validation on another trajectory (``ctcgen excite --seed 1``, another period and
   duration, with the true plant): the effort that the description and the identified
   description predict (their inverse dynamics) along the simulated trajectory, against
   the true robot's (the log's u, which is its inverse dynamics at the logged q, qd, qdd),
   and the tracking error of ``ctcgen simulate`` with each as the controller's model.

    python examples/identify_demo.py [--out DIR]

Python is used only for the noise and the comparisons; every other step is
``ctcgen.cli.app([...])``, the ``ctcgen`` command in this process. It prints the
commands and a table of the numbers; DIR keeps every file (docs/img/identify_fit.png is
DIR/fit.png). tests/commands/test_identify_e2e.py runs :func:`run` at a smaller size.
"""
from __future__ import annotations

import argparse
import dataclasses
import shlex
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import ctcgen
from ctcgen.cli import main as ctcgen_main
from ctcgen.commands.logs import read_log, write_log
from ctcgen.description.robot import RobotDescription
from ctcgen.description.yaml_format import to_yaml
from ctcgen.model.recursive import RecursiveFormulation

ROOT = Path(__file__).resolve().parent.parent
#: Sensor noise of the noisy log (Gaussian): q in rad or m, u as a share of each joint's
#: effort RMS over the log.
Q_NOISE, U_NOISE, NOISE_SEED = 1e-4, 0.02, 7
#: ``ctcgen excite`` options of the identification and the validation trajectories.
EXCITATION = ("--periods", "5", "--harmonics", "5", "--duration", "20", "--restarts", "4",
              "--seed", "0")
VALIDATION = ("--periods", "2", "--harmonics", "4", "--duration", "12", "--restarts", "1",
              "--seed", "1")


def without_friction(desc: RobotDescription) -> RobotDescription:
    """``desc`` with no friction and no armature: the description to identify."""
    return dataclasses.replace(desc, joints=tuple(dataclasses.replace(
        j, viscous=0.0, coulomb=0.0, armature=0.0) for j in desc.joints))


def true_robot(desc: RobotDescription) -> RobotDescription:
    """``desc`` with masses x1.2, x0.8, ... (by link), COMs moved by (1, -0.6, 0.8) cm,
    and more viscous and Coulomb friction and armature at every moving joint."""
    links = tuple(dataclasses.replace(
        lk, mass=lk.mass * (1.2 if i % 2 == 0 else 0.8),
        com=tuple(float(c) for c in np.array(lk.com) + np.array([0.01, -0.006, 0.008])))
        for i, lk in enumerate(desc.links))
    joints = tuple(j if j.type == "fixed" else dataclasses.replace(
        j, viscous=1.5 * j.viscous + 0.1, coulomb=2.0 * j.coulomb + 0.05,
        armature=1.3 * j.armature + 0.005) for j in desc.joints)
    return dataclasses.replace(desc, links=links, joints=joints)


def cli(*args: str | Path, echo: bool = True) -> None:
    """Run ``ctcgen ARGS`` (in this process); it must succeed."""
    argv = [str(a) for a in args]
    if echo:
        print("$ ctcgen " + shlex.join(argv), flush=True)
    code = ctcgen_main(argv)
    if code != 0:
        raise SystemExit(f"ctcgen {' '.join(argv)}: exit {code}")


def rms(x: np.ndarray, axis: int | None = None) -> np.ndarray:
    return np.sqrt(np.mean(np.asarray(x) ** 2, axis=axis))


def csv_columns(path: Path, prefix: str, names: Sequence[str]) -> np.ndarray:
    """The columns ``prefix_<joint>`` (N, nq) of a ``simulate --csv`` file."""
    with path.open() as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, [header.index(f"{prefix}_{j}") for j in names]]


@dataclass
class Numbers:
    """What the demo measures (per-joint arrays in q's order)."""

    joint_names: tuple[str, ...]
    samples: int = 0
    exact_error: float = float("nan")  # max |pi_b - pi_b_true| / |pi_b_true|
    exact_worst: str = ""
    u_rms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    noisy_error: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per base param
    prediction: tuple[float, float] = (float("nan"), float("nan"))  # RMS description, identified
    prediction_joints: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
    tracking: tuple[float, float] = (float("nan"), float("nan"))
    tracking_joints: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
    tracking_true: float | None = None  # with the true robot's own model: the floor
    seconds: dict[str, float] = field(default_factory=dict)

    def ratio(self, pair: tuple[float, float]) -> float:
        return pair[0] / pair[1]

    def table(self) -> list[str]:
        names = ", ".join(self.joint_names)
        lines = [
            "| quantity | description | identified | ratio |",
            "|---|---|---|---|",
            f"| exact log: max relative error of pi_b (least squares) | | "
            f"{self.exact_error:.2g} ({self.exact_worst}) | |",
            f"| noisy log: median / max relative error of pi_b (consistent) | | "
            f"{np.median(self.noisy_error):.2g} / {np.max(self.noisy_error):.2g} | |",
            f"| validation: effort prediction RMS, all joints | {self.prediction[0]:.4g} | "
            f"{self.prediction[1]:.4g} | {self.ratio(self.prediction):.1f} |",
            f"| validation: effort prediction RMS per joint ({names}) | "
            f"{_joints(self.prediction_joints[0])} | {_joints(self.prediction_joints[1])} | |",
            f"| validation: tracking RMS on the true robot, all joints | {self.tracking[0]:.4g} | "
            f"{self.tracking[1]:.4g} | {self.ratio(self.tracking):.1f} |",
            f"| validation: tracking RMS per joint ({names}) | "
            f"{_joints(self.tracking_joints[0])} | {_joints(self.tracking_joints[1])} | |"]
        if self.tracking_true is not None:
            lines.append(f"| validation: tracking RMS with the true robot's own model | | "
                         f"{self.tracking_true:.4g} (the floor) | |")
        return lines


def _joints(x: np.ndarray) -> str:
    return ", ".join(f"{v:.3g}" for v in x)


def write_robots(out: Path, source: Path = ROOT / "examples" / "arm3.yaml"
                 ) -> tuple[Path, Path]:
    """Write DESC (``source`` without friction and armature) and the true robot as YAML
    in ``out``: (description path, true robot path)."""
    given = ctcgen.load_description(source)
    stem = given.name
    desc_path, true_path = out / f"{stem}.yaml", out / f"{stem}_true.yaml"
    desc_path.write_text(to_yaml(without_friction(given), f"{source.name} without friction "
                                                          "and armature: the description"))
    true_path.write_text(to_yaml(true_robot(given), f"the 'true' {stem} of "
                                 "examples/identify_demo.py: masses x1.2 / x0.8, COMs moved "
                                 "by (1, -0.6, 0.8) cm, more friction and armature"))
    return desc_path, true_path


def with_plant(scenario: Path, plant: Path, out: Path) -> Path:
    """``scenario`` with ``plant: {description: PLANT}`` appended, written to ``out`` (in
    the same folder, so that its relative ``robot:`` still holds)."""
    rel = plant.relative_to(out.parent).as_posix()
    out.write_text(scenario.read_text() + f"plant: {{description: {rel}}}\n")
    return out


def run(out: Path, source: Path = ROOT / "examples" / "arm3.yaml",
        excitation: Sequence[str] = EXCITATION, validation: Sequence[str] = VALIDATION,
        floor: bool = True, plot: bool = True, echo: bool = True) -> Numbers:
    """The chain, in ``out``; returns the measured numbers (see the module docstring)."""
    out.mkdir(parents=True, exist_ok=True)
    q = () if echo else ("-q",)
    clock = {}
    start = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal start
        now = time.perf_counter()
        clock[name] = now - start
        start = now

    desc_path, true_path = write_robots(out, source)
    desc = ctcgen.load_description(desc_path)
    names = desc.joint_names
    build = out / "build"
    model_dir, identified_dir = build / desc.name, build / "identified"
    # 1-3: the identification log
    cli("excite", desc_path, "-o", out / "excite.yaml", "--build-dir", model_dir, *excitation,
        *q, echo=echo)
    lap("excite")
    scenario = with_plant(out / "excite.yaml", true_path, out / "log.yaml")
    cli("simulate", desc_path, "-s", scenario, "-o", model_dir, "--csv", out / "log.csv", *q,
        echo=echo)
    lap("simulate")
    # 4: exact, least squares; pi_b by the description's base map
    base = ctcgen.base_parameters(desc)
    true_pi = RecursiveFormulation.of(ctcgen.load_description(true_path)).parameters()
    pi_b_true = base.to_base(true_pi)
    cli("identify", desc_path, "--data", out / "log.csv", "-o", out / "exact.yaml",
        "--no-consistent", "--report", out / "exact.md", "--force", *q, echo=echo)
    exact = base.to_base(RecursiveFormulation.of(
        ctcgen.load_description(out / "exact.yaml")).parameters())
    error = np.abs(exact - pi_b_true) / np.abs(pi_b_true)
    lap("identify exact")
    # 5: noisy, consistent
    log = read_log(out / "log.csv", desc)
    rng = np.random.default_rng(NOISE_SEED)
    u_rms = rms(log.u, axis=0)
    write_log(out / "noisy.csv", names, log.t, log.q + rng.normal(0, Q_NOISE, log.q.shape),
              log.u + rng.normal(0, 1, log.u.shape) * U_NOISE * u_rms)
    if echo:
        print(f"noisy.csv: log.csv without qd, qdd; q + N(0, {Q_NOISE:g}), u + N(0, "
              f"{U_NOISE:.0%} of each joint's RMS: "
              f"{', '.join(f'{U_NOISE * x:.3g}' for x in u_rms)})")
    cli("identify", desc_path, "--data", out / "noisy.csv", "-o", out / "identified.yaml",
        "--report", out / "report.md", *(("--plot", out / "fit.png") if plot else ()),
        "--force", *q, echo=echo)
    identified = ctcgen.load_description(out / "identified.yaml")
    noisy = base.to_base(RecursiveFormulation.of(identified).parameters())
    lap("identify noisy")
    cli("build", out / "identified.yaml", "-o", identified_dir, *q, echo=echo)
    lap("build identified")
    # 6: validation, with the true robot as the plant
    cli("excite", desc_path, "-o", out / "validation_excite.yaml", "--build-dir", model_dir,
        *validation, *q, echo=echo)
    lap("excite validation")
    check = with_plant(out / "validation_excite.yaml", true_path, out / "validation.yaml")
    runs = [("description", desc_path, model_dir), ("identified", out / "identified.yaml",
                                                    identified_dir)]
    if floor:
        runs.append(("true", true_path, build / "true"))
    tracking = {}
    for label, robot, folder in runs:
        csv = out / f"validation_{label}.csv"
        cli("simulate", robot, "-s", check, "-o", folder, "--csv", csv, *q, echo=echo)
        tracking[label] = rms(csv_columns(csv, "q", names) - csv_columns(csv, "q_ref", names),
                              axis=0)
    lap("simulate validation")
    # the efforts along the trajectory the description's run made (the true robot's: u)
    val = read_log(out / "validation_description.csv", desc)
    assert val.qd is not None and val.qdd is not None
    predicted = {label: ctcgen.load(folder).inverse_dynamics(val.q, val.qd, val.qdd) - val.u
                 for label, folder in (("description", model_dir),
                                       ("identified", identified_dir))}
    pd_, pi_ = predicted["description"], predicted["identified"]
    td, ti = tracking["description"], tracking["identified"]
    return Numbers(
        joint_names=names, samples=log.n, exact_error=float(error.max()),
        exact_worst=base.base_names[int(np.argmax(error))], u_rms=u_rms,
        noisy_error=np.abs(noisy - pi_b_true) / np.abs(pi_b_true),
        prediction=(float(rms(pd_)), float(rms(pi_))),
        prediction_joints=(rms(pd_, axis=0), rms(pi_, axis=0)),
        tracking=(float(rms(td)), float(rms(ti))), tracking_joints=(td, ti),
        tracking_true=float(rms(tracking["true"])) if floor else None, seconds=clock)


def main() -> None:
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--out", type=Path, help="folder for every file (default: a temporary one)")
    args = p.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="identify-demo-"))
    numbers = run(out)
    print()
    print(f"arm3: {numbers.samples} samples at 1 kHz; effort RMS per joint "
          f"{_joints(numbers.u_rms)}; noise: q {Q_NOISE:g}, u {_joints(U_NOISE * numbers.u_rms)}")
    for line in numbers.table():
        print(line)
    print("wall time [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in numbers.seconds.items()))
    print(f"outputs in {out}")


if __name__ == "__main__":
    main()
