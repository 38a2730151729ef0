"""Every MJCF model of the installed pip packages against MuJoCo and Pinocchio (issue 26 §3).

    python bench/mjcf_sweep.py                  # the table on stdout
    python bench/mjcf_sweep.py --build          # ... and the compiled kernels checked too
    python bench/mjcf_sweep.py --build --write-docs   # ... and the table in docs/mjcf.md

Models: gymnasium's MuJoCo assets, dm_control's suite, gymnasium-robotics' assets
(``pip install gymnasium dm_control gymnasium-robotics``), mujoco's own test models and
ctcgen's MJCF test fixtures. Each file is
read with ctcgen's MJCF reader (:mod:`ctcgen.description.mjcf`) and either refused, for a
reason about dynamics (a free or ball joint, a coupling tendon, an equality constraint;
a model refused for a coupling that ``--mimic independent`` drops is tried again with it),
or checked at STATES random states (q in the joint ranges or [-pi, pi], qd in [-2, 2]):

- M: the description's numeric reference (``ctcgen.model.reference``: Newton-Euler,
  independent of the kernels) against MuJoCo's ``mj_fullM`` (armature included), and,
  with ``--build``, the compiled ``mass_matrix`` kernel too;
- bias: C qd + G against MuJoCo's ``qfrc_bias`` (``mj_rne``), the same state;
- damping: the viscous friction -b qd against MuJoCo's ``qfrc_passive`` of the damping
  alone (springs, gravity compensation and fluid forces switched off in that call);
- Pinocchio: M (``crba``, which adds the ``armature`` it reads) and ``rnea`` where
  ``pin.buildModelFromMJCF`` loads the file as a fixed-base model.

Errors are normwise relative, max over states of |a - b| / max(|b|, tiny); the rule is 1e-9.
A refusal for any other reason (or a disagreement) is a bug: exit status 1.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "mjcf.md"
BEGIN, END = "<!-- mjcf_sweep: begin -->", "<!-- mjcf_sweep: end -->"
STATES = 20
RTOL = 1e-9
REASONS = (
    ("free joint", r"a free joint"), ("ball joint", r"a ball joint"),
    ("coupling tendon", r"the tendon couples joints"),
    ("spatial tendon", r"the tendon pulls on bodies along a path"),
    ("equality constraint", r"equality constraint"),
    ("mocap body with children", r"a mocap body with children"),
    ("no joint", r"no hinge or slide joint"),
)


def package_dir(name: str, sub: str) -> Path | None:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations))) / sub


def model_files() -> list[tuple[str, Path]]:
    """(label, path) of every MJCF model the sweep covers."""
    from ctcgen.description.mjcf import iter_mjcf_files

    out = []
    for label, folder in (("gymnasium", package_dir("gymnasium", "envs/mujoco/assets")),
                          ("dm_control", package_dir("dm_control", "suite")),
                          ("gymnasium_robotics", package_dir("gymnasium_robotics",
                                                             "envs/assets")),
                          ("mujoco", package_dir("mujoco", "testdata")),
                          ("ctcgen", ROOT / "tests" / "fixtures" / "mjcf")):
        if folder is None or not folder.is_dir():
            continue
        for f in iter_mjcf_files(str(folder)):
            if label == "ctcgen" and "bad" in Path(f).parts:
                continue
            out.append((f"{label}/{Path(f).relative_to(folder)}", Path(f)))
    return out


def relative(a: np.ndarray, b: np.ndarray) -> float:
    """max over states of ||a - b|| / ||b|| (|| || the max norm; 0 / 0 is 0)."""
    a, b = np.asarray(a), np.asarray(b)
    axes = tuple(range(1, a.ndim))
    num = np.max(np.abs(a - b), axis=axes)
    den = np.maximum(np.max(np.abs(b), axis=axes), 1e-300)
    return float(np.max(np.where(num == 0, 0.0, num / den)))


def states(desc, n: int = STATES, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo = np.array([j.lower if np.isfinite(j.lower) else -np.pi for j in desc.actuated])
    hi = np.array([j.upper if np.isfinite(j.upper) else np.pi for j in desc.actuated])
    return rng.uniform(lo, hi, (n, desc.nq)), rng.uniform(-2, 2, (n, desc.nq))


def mujoco_terms(model, q: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
    """MuJoCo's M (mj_fullM), qfrc_bias and the damping part of qfrc_passive per state."""
    import mujoco

    data = mujoco.MjData(model)
    out: dict[str, list[np.ndarray]] = {"M": [], "bias": [], "damping": []}
    saved = model.opt.disableflags
    for qi, qdi in zip(q, qd):
        data.qpos[:], data.qvel[:] = qi, qdi
        mujoco.mj_forward(model, data)
        M = np.zeros((model.nv, model.nv))
        if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
            mujoco.mj_fullM(model, M, data.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            mujoco.mj_fullM(model, data, M)
        out["M"].append(M)
        out["bias"].append(data.qfrc_bias.copy())
        if hasattr(data, "qfrc_damper"):  # the damping part of qfrc_passive
            out["damping"].append(data.qfrc_damper.copy())
        else:  # the passive force with springs off, less gravity compensation
            model.opt.disableflags = saved | mujoco.mjtDisableBit.mjDSBL_SPRING
            mujoco.mj_passive(model, data)
            out["damping"].append(data.qfrc_passive - data.qfrc_gravcomp)
            model.opt.disableflags = saved
    return {k: np.array(v) for k, v in out.items()}


def reference_terms(desc, q: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
    """The description's M, C qd + G and -b qd from the numeric Newton-Euler reference."""
    from ctcgen.model.reference import rnea

    n = desc.nq
    zero = np.zeros_like(q)
    M = np.stack([rnea(desc, q, zero, np.tile(np.eye(n)[i], (len(q), 1)), gravity=False,
                       friction=False) for i in range(n)], axis=-1)
    bias = rnea(desc, q, qd, zero, gravity=True, friction=False)
    viscous = np.array([j.viscous for j in desc.actuated])
    return {"M": M, "bias": bias, "damping": -viscous * qd}


def pinocchio_terms(path: Path, desc, q: np.ndarray, qd: np.ndarray):
    """Pinocchio's M (crba, armature included) and rnea(q, qd, 0), or why it cannot say."""
    try:
        import pinocchio as pin
    except ImportError:
        return None, "no Pinocchio"
    try:
        with open(os.devnull, "w") as null, _quiet(null):
            model = pin.buildModelFromMJCF(str(path))
    except Exception as exc:  # noqa: BLE001 -- any refusal of Pinocchio's is a skip
        return None, " ".join(str(exc).split())[:80]
    names = list(model.names)
    where: dict[str, int] = {}  # joint name -> its index in Pinocchio's v
    for jid in range(1, model.njoints):
        jm, name = model.joints[jid], names[jid]
        if name.startswith("Composite_"):  # a body's several joints, in MuJoCo's order
            first = name.removeprefix("Composite_")
            if first in desc.joint_names:
                k0 = desc.joint_names.index(first)
                for k in range(jm.nv):
                    if k0 + k < desc.nq:
                        where[desc.joint_names[k0 + k]] = jm.idx_v + k
        elif jm.nv == 1:
            where[name] = jm.idx_v
    missing = [n for n in desc.joint_names if n not in where]
    if model.nq != model.nv:
        return None, "its model has joints with nq != nv"
    if missing:
        return None, (f"its parser leaves out joint(s) {', '.join(missing[:3])}"
                      + (", ..." if len(missing) > 3 else ""))
    if model.nv != desc.nq:
        return None, f"its model has {model.nv} dof, MuJoCo's {desc.nq}"
    iv = [where[n] for n in desc.joint_names]
    data = model.createData()
    out: dict[str, list[np.ndarray]] = {"M": [], "bias": []}
    for qi, qdi in zip(q, qd):
        pq, pv = np.zeros(model.nq), np.zeros(model.nv)
        pq[iv], pv[iv] = qi, qdi
        M = pin.crba(model, data, pq)
        M = np.triu(M) + np.triu(M, 1).T
        out["M"].append(M[np.ix_(iv, iv)])
        out["bias"].append(pin.rnea(model, data, pq, pv, np.zeros(model.nv))[iv])
    return {"mass": sum(i.mass for i in model.inertias),
            "gravity": np.array(model.gravity.linear), "M": np.array(out["M"]),
            "bias": np.array(out["bias"])}, ""


class _quiet:
    """Silence a C++ library's prints to stdout (fd 1) for a block."""

    def __init__(self, null):
        self.null = null

    def __enter__(self):
        sys.stdout.flush()
        self.saved = os.dup(1)
        os.dup2(self.null.fileno(), 1)

    def __exit__(self, *exc):
        os.dup2(self.saved, 1)
        os.close(self.saved)


@dataclass
class Result:
    file: str
    outcome: str  # agrees | DISAGREES | refused | skipped | WRONG REFUSAL | ERROR
    nq: int | None = None
    mujoco: float | None = None
    kernel: float | None = None
    pinocchio: float | None = None
    detail: str = ""
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.outcome in ("agrees", "refused", "skipped")


def sweep_one(label: str, path: Path, build: bool, max_build: int) -> Result:
    import mujoco

    from ctcgen.core.errors import DescriptionError
    from ctcgen.description import load_description
    from ctcgen.description.mjcf import compile_mjcf

    start = time.perf_counter()
    mimic = "reject"
    while True:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                desc = load_description(path, mimic=mimic)
            break
        except DescriptionError as exc:
            first = exc.problems[0]
            if first.problem.startswith("MuJoCo: "):  # a fragment, or a file MuJoCo refuses
                return Result(label, "skipped", detail=f"MuJoCo does not compile it: "
                              f"{first.problem.removeprefix('MuJoCo: ')}"[:160],
                              seconds=time.perf_counter() - start)
            if mimic == "reject" and "--mimic independent" in first.fix:
                mimic = "independent"  # couplings mapped like URDF mimic joints: try again
                continue
            why = next((r for r, pat in REASONS if re.search(pat, first.problem)), None)
            text = f"{first.field}: {first.problem}"
            return Result(label, "refused" if why else "WRONG REFUSAL",
                          detail=(f"{why}: {first.field}" if why else text[:160])
                          + (" (with --mimic independent)" if mimic == "independent" else ""),
                          seconds=time.perf_counter() - start)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = compile_mjcf(path.read_text(), str(path))
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    res = Result(label, "", nq=desc.nq)
    if names != list(desc.joint_names):
        return Result(label, "ERROR", desc.nq, detail=f"joint order {desc.joint_names} "
                      f"!= MuJoCo's {names}", seconds=time.perf_counter() - start)
    q, qd = states(desc)
    want = mujoco_terms(model, q, qd)
    got = reference_terms(desc, q, qd)
    res.mujoco = max(relative(got[k], want[k]) for k in want)
    details = ["--mimic independent"] if mimic == "independent" else []
    details += [f"M {relative(got['M'], want['M']):.0e}, bias "
               f"{relative(got['bias'], want['bias']):.0e}"]
    if any(j.viscous for j in desc.actuated):
        details.append(f"damping {relative(got['damping'], want['damping']):.0e}")
    if build and desc.nq <= max_build:
        import ctcgen
        from ctcgen.bindings.kernel import load_kernel

        os.environ.setdefault("CTCGEN_CFLAGS", "-O1 -std=c99")
        with tempfile.TemporaryDirectory() as tmp:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the ignored lines, said by the load
                ctcgen.build(path, Path(tmp) / "out", quiet=True, force=True, resources=False,
                             mimic=mimic)
            kernel = load_kernel(Path(tmp) / "out")
            M = kernel.mass_matrix(q)
            bias = kernel.nonlinear_effects(q, qd) + kernel.friction_force(qd)
            res.kernel = max(relative(M, want["M"]), relative(bias, want["bias"]))
    pin_terms, why = pinocchio_terms(path, desc, q, qd)
    if pin_terms is not None:
        Mp = pin_terms["M"]  # crba adds model.armature to the diagonal (Pinocchio >= 3)
        res.pinocchio = max(relative(got["M"], Mp), relative(got["bias"], pin_terms["bias"]))
        mass = sum(lk.mass for lk in desc.links)
        if res.pinocchio > RTOL and not np.isclose(pin_terms["mass"], mass, rtol=1e-12):
            details.append(f"Pinocchio's parser reads other masses (total "
                           f"{pin_terms['mass']:.4g} kg, MuJoCo's {mass:.4g} kg)")
        elif res.pinocchio > RTOL and not np.array_equal(pin_terms["gravity"], desc.gravity):
            details.append(f"Pinocchio's parser reads another gravity "
                           f"({pin_terms['gravity'].tolist()}, MuJoCo's {list(desc.gravity)})")
    else:
        details.append(f"Pinocchio: {why}")
    worst = max(e for e in (res.mujoco, res.kernel) if e is not None)
    res.outcome = "agrees" if worst <= RTOL else "DISAGREES"
    res.detail = "; ".join(details)
    res.seconds = time.perf_counter() - start
    return res


def _e(x: float | None) -> str:
    return "" if x is None else f"{x:.1e}"


def table(results: list[Result]) -> str:
    head = ["| model | joints | outcome | vs MuJoCo (reference) | vs MuJoCo (kernels) "
            "| vs Pinocchio | detail |", "|---|---|---|---|---|---|---|"]
    rows = [f"| `{r.file}` | {'' if r.nq is None else r.nq} | {r.outcome} | {_e(r.mujoco)} | "
            f"{_e(r.kernel)} | {_e(r.pinocchio)} | {r.detail.replace('|', '/')} |"
            for r in results]
    return "\n".join(head + rows)


def summary(results: list[Result]) -> str:
    counts: dict[str, int] = {}
    for r in results:
        counts[r.outcome] = counts.get(r.outcome, 0) + 1
    worst = max((max(e for e in (r.mujoco, r.kernel) if e is not None)
                 for r in results if r.mujoco is not None), default=None)
    text = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    return f"{len(results)} models: {text}" + (f"; largest error against MuJoCo {worst:.1e}"
                                                if worst else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", default=[], help="models whose label contains a word")
    ap.add_argument("--build", action="store_true", help="compile the kernels and check them")
    ap.add_argument("--max-build", type=int, default=12,
                    help="with --build: only robots with at most this many joints")
    ap.add_argument("--write-docs", action="store_true", help="put the table in docs/mjcf.md")
    args = ap.parse_args(argv)
    results = []
    for label, path in model_files():
        if args.only and not any(w in label for w in args.only):
            continue
        try:
            r = sweep_one(label, path, args.build, args.max_build)
        except Exception as exc:  # noqa: BLE001 -- a crash is a row of the table, not the end
            r = Result(label, "ERROR", detail=" ".join(str(exc).split())[:160])
        results.append(r)
        print(f"{r.file:45s} {r.outcome:13s} nq={r.nq if r.nq is not None else '-':<4} "
              f"mj={_e(r.mujoco):8s} k={_e(r.kernel):8s} pin={_e(r.pinocchio):8s} "
              f"{r.seconds:5.1f} s {r.detail[:90]}", flush=True)
    print(summary(results))
    if args.write_docs:
        text = DOCS.read_text()
        command = "python bench/mjcf_sweep.py" + (f" --build --max-build {args.max_build}"
                                                   if args.build else "") + " --write-docs"
        block = f"{BEGIN}\n{summary(results)}. Generated by `{command}`.\n\n{table(results)}\n{END}"
        a, b = text.index(BEGIN), text.index(END) + len(END)
        DOCS.write_text(text[:a] + block + text[b:])
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
