"""Cost of the BLAS-free base-parameter map (issue 23) against the BLAS/LAPACK one it
replaced, on big trees.

    OPENBLAS_NUM_THREADS=1 python bench/base_map.py            # panda talos tree24
    OPENBLAS_NUM_THREADS=1 python bench/base_map.py --robots chain12 talos

Per robot: the stacked regressor Y at the build's STATES states (as
``RecursiveFormulation.base_parameters`` evaluates it), then the CPU seconds (best of
``--repeat``) of :func:`ctcgen.model.parameters.base_map` (elementwise products and numpy's
fixed-order sums: the same bits on every CPU) and of its peer in this file, the same
Gram-Schmidt with ``@`` and ``np.linalg.norm`` and K from ``np.linalg.lstsq`` (OpenBLAS,
whose kernels numpy picks by CPU), their ratio, and the largest difference of the two
maps (which must pick the same base columns). Robots: ``panda`` (example-robot-data's
Panda, fingers as independent joints), ``talos`` and ``chainN``/``treeN`` as in
bench/tree_build.py. Requires the test extras (example-robot-data).

On a 2-core AMD EPYC (OPENBLAS_NUM_THREADS=1): panda 0.061 s against 0.047 s (1.30),
talos (8192 x 416, NB 296) 2.34 s against 1.43 s (1.63), tree24 0.65 s against 0.53 s
(1.24); the maps agree to 8e-15 (panda, talos) and 4e-13 (tree24) and pick the same
columns.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "bench"), str(ROOT / "tests")]

from tree_build import URDFS, description_path, robots_dir  # noqa: E402

from ctcgen.description import load_description  # noqa: E402
from ctcgen.model.parameters import (  # noqa: E402
    COEFFICIENT_TOLERANCE,
    SEED,
    STATES,
    TOLERANCE,
    base_map,
    sample_states,
)
from ctcgen.model.recursive import RecursiveFormulation  # noqa: E402


def blas_base_map(Y: np.ndarray, tolerance: float = TOLERANCE) -> tuple[list[int], np.ndarray]:
    """The peer: base columns and (nb, np) matrix as base_map computed them before issue
    23, with BLAS (``@``, ``norm``) and LAPACK (``lstsq``)."""
    norms = np.linalg.norm(Y, axis=0)
    live = norms > tolerance * max(float(np.max(norms, initial=0.0)), np.finfo(float).tiny)
    basis = np.zeros((Y.shape[0], 0))
    kept: list[int] = []
    for k in np.flatnonzero(live):
        c = Y[:, k] / norms[k]
        r = c - basis @ (basis.T @ c)
        r = r - basis @ (basis.T @ r)
        res = float(np.linalg.norm(r))
        if res > tolerance:
            kept.append(int(k))
            basis = np.column_stack([basis, r / res])
    rank = int(np.linalg.matrix_rank(Y[:, live] / norms[live],
                                     tol=tolerance * np.sqrt(Y.shape[0])))
    assert rank == len(kept)  # the SVD cross-check, as base_map makes it
    dropped = [k for k in range(Y.shape[1]) if k not in kept]
    K = np.linalg.lstsq(Y[:, kept], Y[:, dropped], rcond=None)[0]
    K[np.abs(K) < COEFFICIENT_TOLERANCE] = 0.0
    matrix = np.zeros((len(kept), Y.shape[1]))
    matrix[np.arange(len(kept)), kept] = 1.0
    matrix[:, dropped] = K
    return kept, matrix


def stacked_regressor(robot: str, work: Path) -> tuple[np.ndarray, tuple[str, ...]]:
    path = (robots_dir() / "panda_description/urdf/panda.urdf" if robot == "panda"
            else description_path(robot, work))
    desc = load_description(path, mimic="independent")
    f = RecursiveFormulation.of(desc)
    n, bodies = f.model.nq, f.model.bodies
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    Yf = ca.Function("Y", [q, qd, qdd], [ca.densify(f.regressor(q, qd, qdd))])
    xs = sample_states(np.array([b.lower for b in bodies]), np.array([b.upper for b in bodies]),
                       np.array([b.kind == "revolute" for b in bodies]), STATES, SEED)
    Y = np.array(Yf.map(STATES)(*[x.T for x in xs]))
    npar = Y.shape[1] // STATES
    return Y.reshape(n, STATES, npar).transpose(1, 0, 2).reshape(-1, npar), f.parameter_names()


def best_cpu(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", nargs="+", default=["panda", "talos", "tree24"],
                    help=f"panda, {', '.join(URDFS)}, chainN, treeN (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="base_map-"))  # the random trees' descriptions
    print("| robot | Y rows x NP | NB | base_map CPU [s] | BLAS peer CPU [s] | ratio | "
          "max abs K difference |")
    print("|---|---|---|---|---|---|---|")
    for robot in args.robots:
        Y, names = stacked_regressor(robot, work)
        ours = base_map(Y, names, states=STATES, seed=SEED)
        kept, matrix = blas_base_map(Y)
        assert list(ours.columns) == kept, f"{robot}: the two maps chose other base columns"
        t_ours = best_cpu(lambda Y=Y, names=names: base_map(Y, names, states=STATES, seed=SEED),
                          args.repeat)
        t_peer = best_cpu(lambda Y=Y: blas_base_map(Y), args.repeat)
        print(f"| {robot} | {Y.shape[0]} x {Y.shape[1]} | {ours.nb} | {t_ours:.3f} | "
              f"{t_peer:.3f} | {t_ours / t_peer:.2f} | "
              f"{float(np.max(np.abs(ours.matrix - matrix))):.1e} |")


if __name__ == "__main__":
    main()
