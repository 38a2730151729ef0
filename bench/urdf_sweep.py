"""Every URDF of example-robot-data against ctcgen and Pinocchio (issue 12).

    python bench/urdf_sweep.py                      # the whole sweep, a table on stdout
    python bench/urdf_sweep.py --write-docs         # ... and the table in docs/urdf.md
    python bench/urdf_sweep.py --only panda ur5     # files whose path contains a word

The rule: every URDF that Pinocchio's ``buildModelFromUrdf`` loads (fixed base) either
builds with ctcgen (``compile=True``, the recursive formulation, exactly as a user's
``ctcgen build FILE`` would) and agrees with Pinocchio at 20 random states to a normwise
relative error of 1e-9 -- ``mass_matrix`` against ``crba``, ``inverse_dynamics`` plus
the friction force against ``rnea`` (Pinocchio's algorithms have no friction; the
friction force is checked separately against the ``damping`` and ``friction``
Pinocchio reads), ``gravity_vector`` against ``computeGeneralizedGravity`` -- or is
refused for a reason about dynamics: a floating or planar joint, a mimic joint without
``--mimic independent``, an inertia that is not physical, a massless leaf that leaves M
singular (or a configuration where joints together move no inertia), no actuated joint at
all. A file refused for mimic joints is tried again with
``--mimic independent`` (what Pinocchio's parser does by default). A refusal for any
other reason is a bug of the loader and is reported as such (exit status 1).

With ``--precision float`` each file that builds is built in float instead
(``--no-resources``) and checked by ``ctcgen verify`` against the numeric Newton-Euler
reference at FLOAT_STATES random states plus the edge states, at verify's float
tolerance (1e-4; for the functions that solve with M, per state max(1e-4, nq u cond(M))
up to 1e-2): outcome ``verifies`` or ``FAILS VERIFY``; the error column is then the
largest error / tolerance over the functions, the detail the errors of
``forward_dynamics`` and ``forward_dynamics_derivatives``, the largest cond(M) and any
function that failed.

Each file runs in its own process with a time cap (``--cap``, default 300 s); files
with more than ``--max-joints`` actuated joints (default 60) are not built ("too large
for the sweep"). Compiling the extension dominates the time of large robots, so the
sweep compiles with ``CTCGEN_CFLAGS="-O1 -std=c99 -DNAME_NO_TARGET_CLONES"`` (one
copy of the code instead of three; the clones are bitwise equal to it, see
tests/codegen/test_kernels.py); ``--default-cflags`` keeps ctcgen's own flags. Requires the
test extras (``pip install -e ".[test]"``).
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "urdf.md"
BEGIN, END = "<!-- urdf_sweep: begin -->", "<!-- urdf_sweep: end -->"
STATES = 20
RTOL = 1e-9
FLOAT_STATES = 200

# refusal message -> the dynamics reason it names; anything else is a loader bug
REASONS = (
    ("floating joint", r"a floating joint is not actuated"),
    ("planar joint", r"a planar joint is not actuated"),
    ("mimic joint", r"mimics joint .*: computed-torque control needs every joint actuated"),
    ("inertia not physical", r"inertia is not positive semi-definite|break the triangle "
                             r"inequalit|zero mass must have zero inertia"),
    ("massless leaf: M singular", r"moves no mass or inertia, so the mass matrix is singular"),
    ("M singular", r"mass matrix is not positive definite at q ="),
    ("no actuated joint", r"the URDF has no <joint>|no revolute or prismatic joint"),
)


def robots_dir() -> Path:
    """example-robot-data's robots folder (cmeel prefix of the installed package)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def reason(message: str) -> str | None:
    """The dynamics reason a refusal names, or None (a refusal for no dynamic reason)."""
    for label, pattern in REASONS:
        if re.search(pattern, message):
            return label
    return None


def pinocchio_model(path: Path):
    """Pinocchio's fixed-base model of ``path``, or the one-line reason it refuses it."""
    import pinocchio as pin

    try:
        return pin.buildModelFromUrdf(str(path)), None
    except Exception as exc:  # noqa: BLE001 -- any refusal of Pinocchio's is a skip
        return None, " ".join(str(exc).replace(str(path), path.name).split())[:200]


def compare(kernel, desc, model) -> dict[str, float]:
    """Normwise relative errors of our kernel against Pinocchio at STATES random states.

    Joints are matched by name (Pinocchio orders siblings by name, we by file order);
    continuous joints are (cos, sin) in Pinocchio's q."""
    import pinocchio as pin

    from ctcgen.commands.verify import relative_error

    names = list(model.names)
    ids = [names.index(n) for n in desc.joint_names]
    iv = [model.joints[i].idx_v for i in ids]
    if model.nv != desc.nq:
        raise AssertionError(f"Pinocchio has nv = {model.nv}, ctcgen nq = {desc.nq}")
    rng = np.random.default_rng(1)
    lo = np.array([j.lower if np.isfinite(j.lower) else -np.pi for j in desc.actuated])
    hi = np.array([j.upper if np.isfinite(j.upper) else np.pi for j in desc.actuated])
    n = desc.nq
    q, qd, qdd = rng.uniform(lo, hi, (STATES, n)), rng.uniform(-2, 2, (STATES, n)), \
        rng.uniform(-5, 5, (STATES, n))
    data = model.createData()
    want: dict[str, list[np.ndarray]] = {"rnea": [], "crba": [], "gravity": []}
    for i in range(STATES):
        pq = pin.neutral(model)
        for k, jid in enumerate(ids):
            jm = model.joints[jid]
            if jm.nq == 2:  # continuous: (cos, sin)
                pq[jm.idx_q:jm.idx_q + 2] = np.cos(q[i, k]), np.sin(q[i, k])
            else:
                pq[jm.idx_q] = q[i, k]
        pv, pa = np.zeros(model.nv), np.zeros(model.nv)
        pv[iv], pa[iv] = qd[i], qdd[i]
        want["rnea"].append(pin.rnea(model, data, pq, pv, pa)[iv])
        M = pin.crba(model, data, pq)
        M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
        want["crba"].append(M[np.ix_(iv, iv)])
        want["gravity"].append(pin.computeGeneralizedGravity(model, data, pq)[iv])
    damping, friction = np.asarray(model.damping)[iv], np.asarray(model.friction)[iv]
    u_f = kernel.friction_force(qd)
    # M qdd + C qd + G - u_f = u: rnea (no friction) is inverse_dynamics + u_f
    return {
        "mass_matrix": relative_error(kernel.mass_matrix(q), np.array(want["crba"])),
        "inverse_dynamics": relative_error(kernel.inverse_dynamics(q, qd, qdd) + u_f,
                                           np.array(want["rnea"])),
        "gravity_vector": relative_error(kernel.gravity_vector(q), np.array(want["gravity"])),
        "friction_force": relative_error(u_f, -(damping * qd + friction * np.sign(qd)))
        if np.any(damping) or np.any(friction) else float(np.max(np.abs(u_f))),
    }


@dataclasses.dataclass
class Result:
    file: str
    # agrees | DISAGREES | refused | WRONG REFUSAL | skipped | too large | ERROR; in float
    # verifies | FAILS VERIFY
    outcome: str
    detail: str = ""
    nq: int | None = None
    mimic: str = "reject"
    error: float | None = None
    seconds: float = 0.0
    strict: str = ""  # what --strict adds: the inertia refusal, if any

    @property
    def ok(self) -> bool:
        return self.outcome in ("agrees", "verifies", "refused", "skipped", "too large")


FAST_CFLAGS = "-O1 -std=c99 -D{NAME}_NO_TARGET_CLONES"


def sweep_one(path: Path, max_joints: int = 60, build: bool = True,
              out: Path | None = None, fast: bool = True, precision: str = "double",
              states: int = FLOAT_STATES) -> Result:
    """One URDF through the rule (in this process); in float, built in float and
    verified (see the module docstring) at ``states`` random states."""
    import ctcgen
    from ctcgen.bindings.kernel import load_kernel
    from ctcgen.core.errors import CtcgenError, DescriptionError
    from ctcgen.description import load_description

    start = time.perf_counter()
    rel = str(path.relative_to(robots_dir())) if path.is_relative_to(robots_dir()) else str(path)
    model, why = pinocchio_model(path)
    if model is None:
        return Result(rel, "skipped", f"Pinocchio cannot load it: {why}")
    res = Result(rel, "", nq=model.nv)

    def load(mimic: str, strict: bool = False):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the triangle-inequality warnings
            return load_description(path, mimic=mimic, strict=strict)

    desc = None
    for mimic in ("reject", "independent"):
        res.mimic = mimic
        try:
            desc = load(mimic)
            break
        except DescriptionError as exc:
            first = exc.problems[0]
            label = reason(str(first))
            res.detail = f"{label}: {first.field}: {first.problem}" if label else str(first)
            if label != "mimic joint":
                res.outcome = "refused" if label else "WRONG REFUSAL"
                res.seconds = time.perf_counter() - start
                return res
    assert desc is not None
    res.nq = desc.nq
    try:
        load(res.mimic, strict=True)
    except DescriptionError as exc:
        res.strict = f"{reason(str(exc.problems[0])) or 'refused'}: {exc.problems[0].field}"
    if desc.nq > max_joints or not build:
        res.outcome = "too large" if build else "loads"
        if build:
            res.detail = f"too large for the sweep ({desc.nq} joints > {max_joints})"
        res.seconds = time.perf_counter() - start
        return res
    saved = os.environ.get("CTCGEN_CFLAGS")
    if fast and saved is None:
        os.environ["CTCGEN_CFLAGS"] = FAST_CFLAGS.format(NAME=desc.name.upper())
    with tempfile.TemporaryDirectory() as tmp:
        target = out or Path(tmp) / "out"
        try:
            ctcgen.build(path, target, quiet=True, formulation="recursive", mimic=res.mimic,
                         force=True, precision=precision,
                         resources=False if precision == "float" else None)
        except CtcgenError as exc:
            text = " ".join(str(exc).split())
            label = reason(text)
            if isinstance(exc, DescriptionError):  # as for the load's refusals: no path
                first = exc.problems[0]
                text = re.sub(r"q = \[(0\.0, )*0\.0\]", "q = 0",
                              f"{first.field}: {first.problem}")
            res.outcome = "refused" if label else "ERROR"
            res.detail = f"{label}: {text}" if label else text
            res.seconds = time.perf_counter() - start
            return res
        finally:  # in-process callers (the tests) keep their own flags
            if saved is None:
                os.environ.pop("CTCGEN_CFLAGS", None)
        kernel = load_kernel(target)
        if precision == "float":
            return _float_result(res, kernel, desc, states, start)
        errors = compare(kernel, desc, model)
    res.error = max(errors.values())
    res.outcome = "agrees" if res.error <= RTOL else "DISAGREES"
    res.detail = ", ".join(f"{k} {v:.1e}" for k, v in errors.items())
    if res.mimic == "independent":
        res.detail = "--mimic independent; " + res.detail
    res.seconds = time.perf_counter() - start
    return res


def _float_result(res: Result, kernel, desc, states: int, start: float) -> Result:
    """``res`` completed by ``ctcgen verify`` of a float build (numeric reference)."""
    from ctcgen.commands.verify import verify

    report = verify(kernel, desc, n=states, policy="numeric")
    res.outcome = "verifies" if report.ok else "FAILS VERIFY"
    res.error = max(report.margins.values())
    failed = [name for name in report.errors if not report.passed(name)]
    res.detail = (f"FD {report.errors['forward_dynamics']:.1e}, FDD "
                  f"{report.errors['forward_dynamics_derivatives']:.1e}, cond(M) "
                  f"{report.cond:.1e}" + (f"; FAIL: {', '.join(failed)}" if failed else ""))
    if res.mimic == "independent":
        res.detail = "--mimic independent; " + res.detail
    res.seconds = time.perf_counter() - start
    return res


def run_capped(path: Path, cap: float, max_joints: int, fast: bool = True,
               precision: str = "double") -> Result:
    """sweep_one in a child process, killed after ``cap`` seconds."""
    rel = str(path.relative_to(robots_dir()))
    cmd = [sys.executable, __file__, "--one", str(path), "--max-joints", str(max_joints),
           "--precision", precision]
    cmd += [] if fast else ["--default-cflags"]
    start = time.perf_counter()
    # a session of its own, so that the compiler it runs goes with it on timeout
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"},
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=cap)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return Result(rel, "too large", f"too large for the sweep: not done in {cap:.0f} s",
                      seconds=cap)
    except BaseException:  # Ctrl-C: no orphaned build left running
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        tail = " ".join(stderr.split())[-200:]
        return Result(rel, "ERROR", f"exit {proc.returncode}: {tail}",
                      seconds=time.perf_counter() - start)
    return Result(**json.loads(lines[-1]))


SHORT = (("mass_matrix", "M"), ("inverse_dynamics", "ID"), ("gravity_vector", "G"),
         ("friction_force", "u_f"), ("0.0e+00", "0"))


def table(results: list[Result]) -> str:
    """Markdown, one row per file; errors: M (crba), ID (rnea), G, u_f (friction)."""
    head = ["| file | outcome | nq | max rel. error | time [s] | detail | `--strict` |",
            "|---|---|---|---|---|---|---|"]
    rows = []
    for r in results:
        err = f"{r.error:.1e}" if r.error is not None else ""
        nq = "" if r.nq is None else str(r.nq)
        detail = r.detail.replace(str(robots_dir()) + os.sep, "").replace("|", "\\|")
        for long, short in SHORT:
            detail = detail.replace(long, short)
        rows.append(f"| `{r.file}` | {r.outcome} | {nq} | {err} | {r.seconds:.1f} | {detail} "
                    f"| {r.strict} |")
    return "\n".join(head + rows)


def summary(results: list[Result]) -> str:
    counts: dict[str, int] = {}
    for r in results:
        key = r.outcome + (" (--mimic independent)" if r.outcome == "agrees" and
                           r.mimic == "independent" else "")
        counts[key] = counts.get(key, 0) + 1
    worst = max((r.error for r in results if r.error is not None), default=None)
    text = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    return f"{len(results)} files: {text}" + (f"; largest error {worst:.1e}" if worst else "")


def write_docs(results: list[Result], command: str) -> None:
    text = DOCS.read_text()
    block = (f"{BEGIN}\n{summary(results)}. Generated by `{command}`.\n\n{table(results)}\n"
             f"{END}")
    if BEGIN in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    DOCS.write_text(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", default=[], help="files whose path contains a word")
    ap.add_argument("--cap", type=float, default=300.0, help="seconds per file (default 300)")
    ap.add_argument("--max-joints", type=int, default=60,
                    help="build only robots with at most this many joints (default 60)")
    ap.add_argument("--write-docs", action="store_true", help="put the table in docs/urdf.md")
    ap.add_argument("--json", help="also write the results to this JSON file")
    ap.add_argument("--from-json", help="no sweep: the table of a --json file (with --write-docs)")
    ap.add_argument("--default-cflags", action="store_true",
                    help="compile with ctcgen's flags (-O2, clones) instead of -O1, no clones")
    ap.add_argument("--precision", choices=("double", "float"), default="double",
                    help="float: build in float and run ctcgen verify instead of comparing "
                         "with Pinocchio")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # the child process of run_capped
    args = ap.parse_args(argv)
    if args.write_docs and args.precision == "float":
        ap.error("--write-docs writes the double sweep's table; drop it with --precision float")
    if args.one:
        sys.setrecursionlimit(max(sys.getrecursionlimit(), 20000))
        result = sweep_one(Path(args.one), args.max_joints, fast=not args.default_cflags,
                           precision=args.precision)
        print(json.dumps(dataclasses.asdict(result)))
        return 0
    if args.from_json:
        results = [Result(**r) for r in json.loads(Path(args.from_json).read_text())]
        print(table(results))
        print(summary(results))
        if args.write_docs:
            write_docs(results, "python bench/urdf_sweep.py --write-docs")
        return 0 if all(r.ok for r in results) else 1
    files = sorted(robots_dir().rglob("*.urdf"))
    if args.only:
        files = [f for f in files if any(w in str(f.relative_to(robots_dir())) for w in args.only)]
    results = []
    for f in sorted(files, key=lambda f: f.stat().st_size):  # small robots first
        r = run_capped(f, args.cap, args.max_joints, fast=not args.default_cflags,
                       precision=args.precision)
        results.append(r)
        results.sort(key=lambda r: r.file)
        err = f"{r.error:.1e}" if r.error is not None else "-"
        print(f"{r.file:62s} {r.outcome:13s} nq={r.nq if r.nq is not None else '-':<4} "
              f"err={err:8s} {r.seconds:6.1f} s  {r.detail[:110]}", flush=True)
        if args.json:  # after every file, so that an interrupted sweep keeps its results
            Path(args.json).write_text(json.dumps([dataclasses.asdict(x) for x in results],
                                                  indent=1))
    print(summary(results))
    if args.write_docs:
        write_docs(results, "python bench/urdf_sweep.py --write-docs")
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
