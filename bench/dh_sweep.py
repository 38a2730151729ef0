"""Every DH model of the Robotics Toolbox (``roboticstoolbox.models.DH``) as a ctcgen
``dh:`` description, against the toolbox's own dynamics (issue 26 §4).

    python bench/dh_sweep.py                  # the table on stdout
    python bench/dh_sweep.py --write-docs     # ... and in docs/dh.md
    python bench/dh_sweep.py --build Puma560  # also build these with ctcgen and check
                                              # the compiled kernels against the toolbox

Each model is written as a table by tests/dh_toolbox.py (Coulomb friction made
symmetric, a link of zero mass with inertia given 1 kg: both tools get the same data),
read by ctcgen, and compared at STATES random states (q, qd, qdd uniform in [-1.5, 1.5])
with ctcgen's numeric Newton-Euler reference of the converted description: M against
``inertia``, C against ``coriolis``, G against ``gravload``, the friction force against
``friction`` and M qdd + C qd + G - u_f against ``rne`` (its compiled C) and
``rne_python``; the error is the largest normwise relative error over the states and
the five quantities. Models the toolbox ships without masses (kinematic models) are
listed as such; a model ctcgen refuses is listed with its first reason. With
``check`` is ``ctcgen check``'s verdict (its mass-matrix test included: a joint whose
moved bodies have no inertia about its axis leaves M singular). With ``--build``, the
named models that pass it are built (``ctcgen build``, compiled with
``CTCGEN_CFLAGS=-O1 -std=c99``) and the kernels' ``mass_matrix``, ``coriolis_matrix``,
``gravity_vector`` and ``inverse_dynamics`` are compared with the toolbox's
``inertia``, ``coriolis``, ``rne_python(q, 0, 0)`` and ``rne_python``.
Requires the test extras (``pip install -e ".[test]"``: roboticstoolbox-python).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
DOCS = ROOT / "docs" / "dh.md"
BEGIN, END = "<!-- dh_sweep: begin -->", "<!-- dh_sweep: end -->"
STATES = 20


def _err(got: np.ndarray, want: np.ndarray) -> float:
    axes = tuple(range(1, want.ndim))
    scale = np.maximum(np.linalg.norm(want, axis=axes), 1e-300)
    return float(np.max(np.linalg.norm(got - want, axis=axes) / scale))


def _worst(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> float:
    return max(_err(got[k], want[k]) if np.any(want[k]) else float(np.abs(got[k]).max())
               for k in want)


def sweep(build: list[str]) -> list[dict[str, str]]:
    import roboticstoolbox as rtb
    from dh_toolbox import dh_yaml, symmetric, toolbox_dynamics

    from ctcgen.core.errors import DescriptionError
    from ctcgen.description.yaml_format import parse_description
    from ctcgen.model.recursive import numeric_mass_matrix
    from ctcgen.model.reference import NumericReference
    from ctcgen.pipeline.stages import check_description

    rows = []
    names = sorted(n for n in dir(rtb.models.DH) if not n.startswith("_"))
    for name in names:
        robot = getattr(rtb.models.DH, name)()
        row = {"model": name, "joints": str(robot.n),
               "convention": "modified" if robot.mdh else "standard",
               "prismatic": str(sum(bool(lk.isprismatic) for lk in robot.links))}
        rows.append(row)
        if not any(lk.m for lk in robot.links):
            row["outcome"] = "kinematic model (no masses in the toolbox)"
            continue
        robot = symmetric(robot)
        text = dh_yaml(robot, name.lower())
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                desc = parse_description(text, f"{name}.yaml")
        except DescriptionError as exc:
            first = exc.problems[0]
            row["outcome"] = (f"refused: {first.field}: {first.problem}"
                              + (f" (+{len(exc.problems) - 1} more)"
                                 if len(exc.problems) > 1 else ""))
            continue
        rng = np.random.default_rng(0)
        q, qd, qdd = (rng.uniform(-1.5, 1.5, (STATES, robot.n)) for _ in range(3))
        want = toolbox_dynamics(robot, q, qd, qdd)
        want_py = np.array([robot.rne_python(*s) for s in zip(q, qd, qdd)])
        ref = NumericReference(desc)
        M, C = ref.mass_matrix(q), ref.coriolis_matrix(q, qd)
        G, F = ref.gravity_vector(q), ref.friction_force(qd)
        u = np.einsum("nij,nj->ni", M, qdd) + np.einsum("nij,nj->ni", C, qd) + G - F
        got = {"M": M, "C": C, "G": G, "friction": F, "rne": u}
        row["reference"] = f"{_worst(got, want):.1e}"
        row["rne_python"] = f"{_err(u, want_py):.1e}"
        if _worst(got, want) > 1e-9 and _err(u, want_py) <= 1e-9:
            bad = [k for k in want if _err(got[k], want[k]) > 1e-9]
            row["note"] = (f"the toolbox's compiled rne ({', '.join(bad)}) disagrees with its "
                           "own rne_python, which ctcgen matches")
        row["outcome"] = "agrees" if _err(u, want_py) <= 1e-9 and (
            _worst(got, want) <= 1e-9 or "note" in row) else "DISAGREES"
        try:
            check_description(desc, numeric_mass_matrix(desc))
            row["check"] = "ok"
        except DescriptionError as exc:
            first = exc.problems[0]
            row["check"] = f"refused: {first.problem}"
        if name in build and row["check"] == "ok":
            zero = np.zeros(robot.n)
            want_g = np.array([robot.rne_python(x, zero, zero) for x in q])
            row["kernels"] = f"{_kernels(text, name, q, qd, qdd, want, want_py, want_g):.1e}"
    return rows


def _kernels(text: str, name: str, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
             want: dict[str, np.ndarray], want_py: np.ndarray, want_g: np.ndarray) -> float:
    import ctcgen

    os.environ.setdefault("CTCGEN_CFLAGS", "-O1 -std=c99")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{name.lower()}.yaml"
        src.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            k = ctcgen.load(ctcgen.build(src, Path(tmp) / "out", resources=False).out_dir)
        M = np.array([k.mass_matrix(x) for x in q])
        C = np.array([k.coriolis_matrix(x, y) for x, y in zip(q, qd)])
        G = np.array([k.gravity_vector(x) for x in q])
        u = np.array([k.inverse_dynamics(x, y, z) for x, y, z in zip(q, qd, qdd)])
        return max(_err(M, want["M"]), _err(C, want["C"]), _err(G, want_g), _err(u, want_py))


def table(rows: list[dict[str, str]]) -> str:
    cols = ["model", "convention", "joints", "prismatic", "outcome", "reference",
            "rne_python", "check", "kernels"]
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(r.get(c, "") for c in cols) + " |")
    notes = [f"- {r['model']}: {r['note']}" for r in rows if "note" in r]
    return "\n".join([*out, *(["", *notes] if notes else [])]) + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write-docs", action="store_true", help=f"write the table into {DOCS}")
    p.add_argument("--build", nargs="*", default=[], metavar="MODEL",
                   help="also build these models and check the compiled kernels")
    args = p.parse_args()
    rows = sweep(args.build)
    text = table(rows)
    print(text)
    if args.write_docs:
        doc = DOCS.read_text()
        start, end = doc.index(BEGIN) + len(BEGIN), doc.index(END)
        DOCS.write_text(doc[:start] + "\n" + text + doc[end:])
    return 1 if any(r.get("outcome") == "DISAGREES" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
