"""What the tests share that is not a fixture: the repo root, the examples, the
tolerances, the one way to build an example, the references and how CI gets them, and
the inputs several test files make (the bad-input fixtures' headers, a log, a scenario
from text, a simulation result without a kernel). Tests import these from here; the
fixtures stay in conftest.py.

RTOL is the agreement demanded between the SymPy reference, the numeric
Newton-Euler reference and the compiled C, in double precision.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ("pendulum", "double_pendulum", "arm3", "hand")
# The hang guards bound CPU seconds (cpu_seconds), not wall time: a busy machine
# stretches the wall time of a test but not the work it does. Expanded, an alias bomb
# or a huge power would compute for minutes; refused, each takes well under a second.
CPU_GUARD_S = 30.0
# A child process that runs past this is killed (subprocess.run(timeout=)): a genuine
# hang ends the test, and minutes leave room for a machine loaded many times over.
KILL_TIMEOUT_S = 600.0
RTOL = 1e-9


def cpu_seconds() -> float:
    """CPU seconds (user and system) of this process, all its threads, and of the child
    processes it has waited for (subprocess.run's): the work a block did is the
    difference of two readings, whatever else the machine runs."""
    import resource
    import time

    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


@contextlib.contextmanager
def at_root() -> Iterator[Path]:
    """Run the block in the repo root (ctcgen records a relative description path as
    given, so builds from here record ``examples/NAME.yaml`` as generated/ does), then
    go back to the previous working directory."""
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        yield ROOT
    finally:
        os.chdir(cwd)


def build_example(name: str, out: Path, precision: str = "double", *,
                  compile: bool = True, resources: bool | None = None,
                  functions: tuple[str, ...] | None = None) -> Path:
    """Build examples/NAME.yaml into ``out`` (forced) from the repo root, so that the
    recorded source is ``examples/NAME.yaml`` as in generated/; returns ``out``.
    ``compile=False`` writes the sources only; ``resources=False`` leaves out the second
    compile of NAME.c that measures resources.json (for a test that does not read it);
    ``functions``: only these functions and what they need (``build --functions``; see
    :func:`build_functions`)."""
    import ctcgen

    with at_root():
        ctcgen.build(f"examples/{name}.yaml", out, precision=precision, compile=compile,
                     force=True, resources=resources, functions=functions)
    return out


def build_functions(name: str, out: Path, *functions: str, precision: str = "double") -> Any:
    """The kernel of examples/NAME.yaml built in ``out`` with only ``functions`` (and what
    they need: ``ctcgen build --functions``), resources.json not measured, loaded: for a
    test that calls a few functions, a fraction of a whole build's derivation and
    compile (the numbers of those functions are the whole build's, bit for bit)."""
    import ctcgen

    build_example(name, out, precision, resources=False, functions=functions)
    return ctcgen.load(out)


#: CTCGEN_TEST_NO_CACHE=1 turns the per-process cache of derivations off (to measure
#: what it saves, or to rule it out when a test fails).
NO_CACHE = os.environ.get("CTCGEN_TEST_NO_CACHE", "") not in ("", "0")


def memoised(function: Any, copy: Any = lambda value: value, ran: Any = None) -> Any:
    """``function`` answering each call from a per-process cache of its results, keyed
    by all its arguments (bound to its signature, defaults applied, so that a parameter
    added to it later is part of the key), where the arguments are hashable and a
    ``progress`` argument, if any, is None or quiet (a call whose stage lines a test reads
    runs afresh). A ``desc`` argument (a RobotDescription) keys by its normalised hash,
    which tells -0.0 from 0.0 as the generated C does, and by the description itself,
    equal only with the same source path, names and file lines, which the results and
    messages may quote. A call that raises is not cached; ``copy`` makes what each call
    gets of a cached value; ``ran()`` is called after each call that ran ``function``.
    conftest.py wraps the derivations with it (CTCGEN_TEST_NO_CACHE=1: no cache)."""
    import functools
    import inspect

    signature = inspect.signature(function)
    cache: dict[tuple[Any, ...], Any] = {}

    @functools.wraps(function)
    def cached(*args: Any, **kwargs: Any) -> Any:
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        items = dict(bound.arguments)
        progress = items.pop("progress", None)
        key: tuple[Any, ...] | None = None
        if not NO_CACHE and (progress is None or getattr(progress, "quiet", False)):
            if "desc" in items:
                items["desc"] = (items["desc"].sha256, items["desc"])
            key = tuple(sorted(items.items()))
            try:
                hash(key)
            except TypeError:
                key = None
        if key is None or key not in cache:
            value = function(*args, **kwargs)
            if ran is not None:
                ran()
            if key is None:
                return value
            cache[key] = value
        return copy(cache[key])

    return cached


def numbers_only_cflags(*names: str) -> str:
    """CTCGEN_CFLAGS for a build whose numbers (or messages) a test checks, not its speed:
    -O0 in C99, and for each robot NAME (as in the manifest; any case) one copy of the
    expression code (NAME_NO_TARGET_CLONES) and the large functions at -O0 as well
    (NAME_LARGE empty, instead of GCC's optimize("O1")). The same IEEE operations in the
    same order as the default build (no contraction into FMA, no reassociation at any -O
    in ISO C; the clones are bitwise equal to the baseline, tests/codegen/test_kernels.py
    checks that), so the same numbers, for a fraction of the compile time. The default
    flags are built and checked by conftest's ``built``, tests/e2e/test_generated.py and
    tests/codegen/test_kernels.py."""
    defines = [f"-D{n.upper()}_{what}" for n in names for what in ("NO_TARGET_CLONES",
                                                                 "LARGE=")]
    return " ".join(["-O0", "-std=c99", *defines])


def recompiled(kernel: Any, out: Path) -> Any:
    """A copy in ``out`` of ``kernel``'s build folder with its extension compiled again,
    under the CTCGEN_CFLAGS and ``ctcgen.bindings.build`` settings in force now, loaded.
    The C sources do not depend on either, so a test that varies only the compile of a
    build copies them instead of deriving the kernels again."""
    import json
    import shutil

    import ctcgen
    from ctcgen.bindings.build import compile_extension, module_name

    src = Path(kernel.out_dir)
    manifest = json.loads((src / "manifest.json").read_text())
    shutil.copytree(src, out, ignore=shutil.ignore_patterns(f"{module_name(manifest)}*"))
    compile_extension(out, manifest)
    return ctcgen.load(out)


def build_sources(name: str, out: Path, precision: str = "double") -> Path:
    """Generate (no compile) examples/NAME.yaml into ``out``; returns ``out``."""
    return build_example(name, out, precision, compile=False)


# ------------------------------------------------------------------ independent references
# What the tests compare against or drive, and how .ci/run installs it. Missing locally, a
# test that needs one skips; missing in CI (CI=true), it fails: a CI that lost Pinocchio or
# QEMU must not stay green by skipping the checks that use them.
_PIP = "pip: .ci/run installs the test extra, python3 -m pip install '.[test]' ({})"
_APT = "apt: .ci/run installs the Debian package {} (as root)"
MODULES = {  # import name -> where .ci/run gets it
    "pinocchio": _PIP.format("pin"),
    "mujoco": _PIP.format("mujoco"),
    "gymnasium": _PIP.format("gymnasium, for its MuJoCo models"),
    "sympy": _PIP.format("sympy, a dependency of ctcgen"),
    "scipy": _PIP.format("scipy"),
    "cvxpy": _PIP.format("cvxpy"),
    "rosbags": _PIP.format("rosbags"),
    "matplotlib": _PIP.format("matplotlib"),
    "PIL": _PIP.format("pillow, a dependency of matplotlib"),
    "PIL.Image": _PIP.format("pillow, a dependency of matplotlib"),
    "cmeel": _PIP.format("example-robot-data, which brings cmeel"),
    "roboticstoolbox": _PIP.format("roboticstoolbox-python"),
    "ruff": _PIP.format("ruff, pinned"),
    "mypy": _PIP.format("mypy, pinned"),
    "xacro": _PIP.format("xacro, the extra ctcgen[xacro]"),
    "build": _PIP.format("build, the PyPA build frontend: the sdist and the wheel"),
    "mkdocs": _PIP.format("mkdocs, the extra ctcgen[docs]"),
    "mkdocstrings": _PIP.format("mkdocstrings[python], the extra ctcgen[docs]"),
}
TOOLS = {  # program -> where .ci/run gets it
    "arm-none-eabi-gcc": _APT.format("gcc-arm-none-eabi"),
    "qemu-system-arm": _APT.format("qemu-system-arm"),
    "clang": _APT.format("clang"),
    "valgrind": _APT.format("valgrind"),
    "make": _APT.format("make"),
    "cmake": _APT.format("cmake"),
    "g++": _APT.format("g++"),
    "clang++": _APT.format("clang"),
    "pkg-config": _APT.format("pkg-config"),
    "gcc": "the CI image's C compiler (Debian: gcc), which every build needs",
    "cc": "the CI image's C compiler (Debian: gcc), which every build needs",
    "nm": "the CI image's binutils (Debian: binutils, a dependency of gcc)",
    "git": "the CI image's git (Debian: git), which checked the repository out",
}
ROBOT_DATA = _PIP.format("example-robot-data")


def in_ci() -> bool:
    """True under CI (the CI variable GitHub, GitLab and .ci/run set to ``true``)."""
    return os.environ.get("CI", "").strip().lower() in {"true", "1", "yes"}


def missing(what: str, how: str) -> NoReturn:
    """A reference the test needs is missing: skip locally, fail under CI=true. The
    message names what is missing and how .ci/run installs it."""
    import pytest

    message = f"{what} is missing ({how})"
    if in_ci():
        pytest.fail(f"CI=true: {message}; a test of an independent reference must not skip "
                    "in CI", pytrace=False)
    pytest.skip(message, allow_module_level=True)


def require(module: str) -> ModuleType:
    """Import ``module`` (a reference the test needs: Pinocchio, MuJoCo, SymPy, ...) or
    skip the test, failing it instead under CI=true (see ``missing``). Works at module
    level as ``pytest.importorskip`` does."""
    import importlib

    if module not in MODULES:
        raise KeyError(f"tests/helpers.py: MODULES has no entry for {module!r}: add it with "
                       "the way .ci/run installs it")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        missing(f"Python module {module!r} ({exc})", MODULES[module])


def require_tool(*tools: str) -> None:
    """Each program on PATH (the ARM toolchain, QEMU, clang, valgrind, ...), or skip the
    test, failing it under CI=true (see ``missing``)."""
    import shutil

    unknown = [t for t in tools if t not in TOOLS]
    if unknown:
        raise KeyError(f"tests/helpers.py: TOOLS has no entry for {unknown}: add it with the "
                       "way .ci/run installs it")
    absent = [t for t in tools if shutil.which(t) is None]
    if absent:
        missing(f"{', '.join(absent)} (not on PATH)", "; ".join(TOOLS[t] for t in absent))


def robot_data(rel: str = "") -> Path:
    """example-robot-data's robots folder, or the file ``rel`` inside it (e.g.
    ``"panda_description/urdf/panda.urdf"``), found from the installed distribution (its
    cmeel prefix); skips the test without it, failing it under CI=true."""
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        missing("example-robot-data (not installed)", ROBOT_DATA)
    robots = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    path = robots / rel if rel else robots
    if not (path.is_file() if rel else path.is_dir()):
        missing(f"example-robot-data's {path}", ROBOT_DATA + "; a release without it?")
    return path


#: The real URDFs of example-robot-data the reference tests use, with the --mimic each
#: needs: name -> (path under robot_data(), mimic).
URDFS = {
    "panda": ("panda_description/urdf/panda.urdf", "independent"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject"),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", "reject"),
    "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", "reject"),
}


def robots_dir() -> Path:
    """example-robot-data's URDFs, found from the installed package (cmeel prefix)."""
    return robot_data()


# ------------------------------------------------ bad-input fixtures (tests/fixtures/bad*)

# file:line:col: field: problem[; fix]
ERROR_LINE = re.compile(r"^(?P<path>[^:]+):(?P<line>[1-9]\d*):(?P<col>[1-9]\d*): "
                        r"(?P<field>[^:]+): (?P<problem>\S.*)$")


def fixture_header(path: Path) -> tuple[list[str], bool]:
    """The ``# expect:`` texts and the ``# strict`` flag of a bad-input fixture's leading
    comments (tests/fixtures/bad, tests/fixtures/bad_overlay)."""
    text = path.read_bytes().decode("utf-8", errors="replace")  # not_utf8.yaml is not UTF-8
    expects, strict = [], False
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        body = line[1:].strip()
        if body.startswith("expect:"):
            expects.append(body[len("expect:"):].strip())
        elif body == "strict":
            strict = True
    return expects, strict


def check_located_errors(err: str, expects: list[str], rel: str) -> None:
    """Every ``expects`` text in ``err``; every error line one of them, in ``rel``,
    ``path:line:col: field: problem``, sorted by line."""
    for text in expects:
        assert text in err, f"missing {text!r} in:\n{err}"
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if line.strip() and not line.startswith("warning:")]
    assert errors, "no error was printed"
    for line in errors:
        m = ERROR_LINE.match(line)
        assert m, f"not 'path:line:col: field: problem': {line!r}"
        assert m["path"] == rel
        assert any(text in line for text in expects), f"unexpected message: {line!r}"
    positions = [tuple(int(g) for g in ERROR_LINE.match(line).group("line", "col"))
                 for line in errors]
    assert positions == sorted(positions), "problems are not sorted by line"


def check_fixture_folder(folder: Path, fixtures: list[Path]) -> None:
    """Every file in ``folder`` (relative to ROOT) is one of ``fixtures``, the cases the
    parametrised tests run (one saved under another suffix would silently never run),
    each with '# expect:' lines, and no two expect the same messages (a copy adds no case)."""
    assert sorted((ROOT / folder).iterdir()) == fixtures
    expected = {p.name: tuple(sorted(fixture_header(p)[0])) for p in fixtures}
    assert [name for name, texts in expected.items() if not texts] == []
    same = sorted(name for name, texts in expected.items()
                  if list(expected.values()).count(texts) > 1)
    assert same == []


def sine_log(folder: Path, t: np.ndarray, derivatives: bool) -> Path:
    """folder/log.csv: a log of examples/double_pendulum.yaml, q = (sin t, cos 2t) and u
    = q, with qd and qdd (= q, not q's derivatives) or without (to be filtered)."""
    import numpy as np

    import ctcgen
    from ctcgen.commands.logs import write_log

    desc = ctcgen.load_description(ROOT / "examples" / "double_pendulum.yaml")
    q = np.column_stack([np.sin(t), np.cos(2 * t)])
    path = folder / "log.csv"
    write_log(path, desc.joint_names, t, q, q, q if derivatives else None,
              q if derivatives else None)
    return path


def without_friction(desc: Any) -> Any:
    """``desc`` (a RobotDescription) with no friction and no armature (what a CAD export
    gives): the description an identification test starts from."""
    import dataclasses

    return dataclasses.replace(desc, joints=tuple(dataclasses.replace(
        j, viscous=0.0, coulomb=0.0, armature=0.0) for j in desc.joints))


def true_robot(desc: Any) -> Any:
    """``desc`` with masses x1.2, x0.8, ... (by link), COMs moved by about 1 cm, and
    more viscous and Coulomb friction and armature at every joint: the "true" robot
    that identification tests log."""
    import dataclasses

    import numpy as np

    links = tuple(dataclasses.replace(
        lk, mass=lk.mass * (1.2 if i % 2 == 0 else 0.8),
        com=tuple(float(c) for c in np.array(lk.com) + np.array([0.01, -0.006, 0.008])))
        for i, lk in enumerate(desc.links))
    joints = tuple(j if j.type == "fixed" else dataclasses.replace(
        j, viscous=1.5 * j.viscous + 0.1, coulomb=2.0 * j.coulomb + 0.05,
        armature=1.3 * j.armature + 0.005) for j in desc.joints)
    return dataclasses.replace(desc, links=links, joints=joints)


def scenario_from_text(folder: Path, text: str, robot: str = "pendulum"):
    """The scenario ``text``, written to folder/scenario.yaml, loaded for
    examples/ROBOT.yaml (messages name ``scenario.yaml``)."""
    from ctcgen.commands.scenario import load_scenario
    from ctcgen.description import load_description

    path = folder / "scenario.yaml"
    path.write_text(text)
    return load_scenario(path, load_description(ROOT / "examples" / f"{robot}.yaml"))


# ------------------------------------------------ simulation results without a kernel


def synthetic_result(nq: int, *, threshold: float = 0.02, t_s: float = 0.3,
                     horizon: float = 1.2, steps: tuple[tuple[float, float], ...] = ((0.2, 0.5),),
                     disturbances: tuple[Any, ...] = (), effort: float | None = 5.0,
                     peak: float = 1.0, saturation: bool = False) -> Any:
    """A SimulationResult, summarised, made without a kernel: a run whose error after
    each step is e0 (1 + w0 t) exp(-w0 t) (the note's critically damped response) on
    every joint; u is a decaying spike of ``peak``."""
    import dataclasses
    import math

    import numpy as np

    from ctcgen.commands.scenario import PlantSpec, Scenario, Trajectory
    from ctcgen.commands.simulation.results import SimulationResult
    from ctcgen.commands.simulation.summary import summarize
    from ctcgen.core.settling import settling_constant

    dt = 1e-3
    sc = Scenario(horizon=horizon, dt=dt, control_every=1, integrator="rk4", q0=(0.0,) * nq,
                  qd0=(0.0,) * nq,
                  trajectories=tuple(Trajectory(j, "steps", {"steps": list(steps)})
                                     for j in range(nq)),
                  disturbances=disturbances, saturation=saturation, plant=PlantSpec())
    t = sc.times()
    q_ref, qd_ref, qdd_ref = sc.reference(nq)
    w0 = settling_constant(threshold) / t_s
    q = np.zeros(nq)[None].repeat(t.size, 0)
    u = np.zeros_like(q)
    before = 0.0
    for t_step, value in steps:
        tau = np.clip(t - t_step, 0.0, None)
        on = t >= t_step - 1e-12
        decay = (1 + w0 * tau) * np.exp(-w0 * tau)
        q[on] = (value - (value - before) * decay[on])[:, None]
        u[on] += (peak * math.copysign(1.0, value - before) * np.exp(-10 * tau[on]))[:, None]
        before = value
    if effort is not None and saturation:
        u = np.clip(u, -effort, effort)
    names = tuple(f"j{i}" for i in range(nq))
    res = SimulationResult(t, q, np.zeros_like(q), u, q_ref, qd_ref, qdd_ref,
                           sc.disturbance(nq), names, sc)
    manifest = {"joints": [{"name": n, "unit": "rad", "effort": effort} for n in names],
                "controller": {"settling_time": [t_s] * nq, "threshold": threshold}}
    return dataclasses.replace(res, summary=tuple(summarize(res, manifest)))


def png_size(path: Path) -> tuple[int, int]:
    """The (width, height) of a PNG file."""
    import struct

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def run_cli(capsys: Any, *argv: str) -> tuple[int, str]:
    """``ctcgen ARGV`` in this process (``capsys``: pytest's fixture): the exit code and
    what it wrote to stderr."""
    from ctcgen.cli import main

    capsys.readouterr()
    code = main(list(argv))
    return code, capsys.readouterr().err


def subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of an argparse parser, by name."""
    (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


# ------------------------------------------------------------------ the laws
# What tests/control/laws/test_<law>.py check of each law that brings its own kernel
# function (pd_gravity, feedforward).


def _law_states(kernel: Any, n: int, seed: int) -> dict[str, Any]:
    import numpy as np

    rng = np.random.default_rng(seed)
    nq = kernel.nq
    return {k: rng.uniform(-s, s, (n, nq)) for k, s in
            (("q", np.pi), ("qd", 2.0), ("q_ref", np.pi), ("qd_ref", 2.0), ("qdd_ref", 5.0))}


def law_matches_reference(built: Any, law: Any, name: str) -> None:
    """Each law's C (the Kernel's array method) against its formula on the numeric
    Newton-Euler reference, rtol 1e-9 (atol 1e-9 times the effort scale)."""
    import numpy as np

    from ctcgen.description import load_description
    from ctcgen.model.reference import NumericReference

    kernel = built(name)
    ref = NumericReference(load_description(ROOT / "examples" / f"{name}.yaml"))
    g = kernel.default_gains()
    x = _law_states(kernel, 50, 7)
    method = getattr(kernel, law.function)
    args = [a[0] for a in law.function_entry.args if a[1] == "in" and a[2] != "gains"]
    got = np.array([method(g, *(x[a][i] for a in args)) for i in range(50)])
    want = law.function_entry.reference(ref, {**x, "kp": np.asarray(g.kp), "kv": np.asarray(g.kv)})
    scale = np.max(np.abs(want))
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)
    # and the formula is what it says: not the plain law (u differs where qdd_ref does)
    ct = np.array([kernel.computed_torque(g, *(x[a][i] for a in
                   ("q", "qd", "q_ref", "qd_ref", "qdd_ref"))) for i in range(50)])
    assert np.max(np.abs(ct - got)) > 1e-3 * scale


def law_settles_to_a_set_point(built: Any, law: Any, name: str) -> None:
    """From rest at 0 to a set point 0.3 (rad or m) per joint, on the model itself: the
    error after eight settling times is below 2 % of the step plus, for a law that
    compensates friction at the reference only (feedforward: u_f(qd_ref) = 0 at a set
    point), the dead band Coulomb friction leaves a PD, coulomb_i / (M0_ii kp_i)."""
    import numpy as np

    kernel = built(name)
    nq, dt, n = kernel.nq, 0.001, 4000
    t_s = np.full(nq, 0.5)
    g = kernel.gains_from_settling_time(t_s)
    q_ref = np.full((n + 1, nq), 0.3)
    zero = np.zeros((n + 1, nq))
    _t, q, _qd, u = kernel.simulate(g, np.zeros(nq), np.zeros(nq), q_ref, zero, zero,
                                    dt=dt, control_every=1, law=law.name)
    assert np.all(np.isfinite(q))
    band = np.zeros(nq)
    if law.name == "feedforward":
        coulomb = np.array([j["coulomb"] for j in kernel.manifest["joints"]])
        band = coulomb / (np.diag(kernel.mass_matrix(q_ref[0])) * np.asarray(g.kp))
    assert np.all(np.abs(q[-1] - 0.3) < 0.02 * 0.3 + band), (q[-1], band)
    # u[0] is the law at the start: check it against the Kernel method
    args = {"q": np.zeros(nq), "qd": np.zeros(nq), "q_ref": q_ref[0], "qd_ref": zero[0],
            "qdd_ref": zero[0]}
    names = [a[0] for a in law.function_entry.args if a[1] == "in" and a[2] != "gains"]
    np.testing.assert_allclose(u[0], getattr(kernel, law.function)(g, *(args[a] for a in names)),
                               rtol=1e-12)


def law_firmware_host_build(law: Any, tmp_path: Path) -> None:
    """make host LAW=<law>: the example compiles warning-free and its step settles."""
    import subprocess

    out = build_sources("pendulum", tmp_path / "pendulum")
    flags = "-std=c99 -O2 -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror"
    proc = subprocess.run(["make", "-C", str(out / "firmware"), "host",
                           f"LAW={law.macro.removeprefix('LAW_')}", f"CFLAGS={flags}"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "largest |q - q_ref|" in proc.stdout


def arm3_log(path: Path, n: int, derivatives: bool, seed: int = 0) -> None:
    """A log of examples/arm3.yaml at 1 kHz along 3 harmonics of 0.5 Hz per joint, u its
    own inverse dynamics plus 1 % noise (CasADi, no build); q, qd, qdd exact."""
    import casadi as ca
    import numpy as np

    import ctcgen
    from ctcgen.commands.logs import write_log
    from ctcgen.model.recursive import RecursiveFormulation

    desc = ctcgen.load_description(ROOT / "examples" / "arm3.yaml")
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * 0.5 * np.arange(1, 4)
    q, qd, qdd = (np.zeros((n, 3)) for _ in range(3))
    for k, (mid, amp) in enumerate(((0.0, 1.0), (0.0, 0.6), (0.1, 0.04))):
        a, b = rng.normal(0, 1, 3) / 3, rng.normal(0, 1, 3) / 3
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        scale = amp / np.sum(np.hypot(a, b) * w / w[0])
        q[:, k] = mid + scale * (s @ a + c @ b)
        qd[:, k] = scale * (c @ (a * w) - s @ (b * w))
        qdd[:, k] = -scale * (s @ (a * w * w) + c @ (b * w * w))
    form = RecursiveFormulation.of(desc)
    x, v, acc = (ca.SX.sym(s_, 3) for s_ in ("q", "qd", "qdd"))
    f = ca.Function("id", [x, v, acc], [form.inverse_dynamics(x, v, acc)])
    u = np.array(f.map(n)(q.T, qd.T, qdd.T)).T
    u = u + rng.normal(0, 1, u.shape) * 0.01 * np.sqrt(np.mean(u ** 2, axis=0))
    write_log(path, desc.joint_names, t, q, u, qd if derivatives else None,
              qdd if derivatives else None)
