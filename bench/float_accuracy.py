"""Where the float error of the functions that solve with M comes from (issue 23).

    python bench/float_accuracy.py ROBOT [-o DIR] [-n STATES] [--mimic independent]

Builds ROBOT in float into DIR (skipped when up to date; ``--no-resources``), then at
the states of ``ctcgen verify`` (float-exact inputs) compares ``forward_dynamics`` and
the three outputs of ``forward_dynamics_derivatives`` (dqdd/dq, dqdd/dqd, M^-1) with
the numeric Newton-Euler reference, in verify's normwise relative error, and with what
other evaluations give:

- ``kernel``: the float kernel; also its error / (u cond(M)) per state, u = 2^-24;
- ``rounded``: the double reference rounded to float (the best any float output can be);
- ``inputs rounded``: the reference's M, u - h, du/dq, du/dqd rounded to float, then
  solved exactly (double) -- and by a float32 Cholesky in numpy: the loss a float solve
  of correctly rounded inputs has;
- ``kernel inputs``: the float kernel's own M, qdd, du/dq and du/dqd
  (``mass_matrix``, ``forward_dynamics``, ``inverse_dynamics_derivatives``), solved
  exactly in double: the kernel's error without its float solve.

If ``kernel inputs`` is as large as ``kernel``, the float solve adds nothing and the
loss is the float roundoff of the inputs amplified by cond(M).
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

U = 2.0 ** -24
F32 = np.float32


def _chol32(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """M^-1 B by a float32 Cholesky factorisation and two float32 triangular solves."""
    L = np.linalg.cholesky(M.astype(F32))
    y = np.linalg.solve(L, B.astype(F32))
    return np.linalg.solve(np.swapaxes(L, 1, 2), y).astype(float)


def main(argv: list[str] | None = None) -> int:
    import ctcgen
    from ctcgen.bindings.kernel import load_kernel
    from ctcgen.commands.verify import condition_numbers, relative_error, sample_states
    from ctcgen.description import load_description
    from ctcgen.model.reference import NumericReference

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robot")
    ap.add_argument("-o", "--out", help="float build folder (default: a folder beside the "
                                        "robot named NAME_float)")
    ap.add_argument("-n", "--states", type=int, default=1000)
    ap.add_argument("--mimic", default="reject", choices=("reject", "independent"))
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        desc = load_description(args.robot, mimic=args.mimic)
    out = Path(args.out or Path(args.robot).with_name(desc.name + "_float"))
    ctcgen.build(args.robot, out, precision="float", mimic=args.mimic, resources=False)
    k = load_kernel(out)
    ref = NumericReference(desc)
    s = {key: v.astype(F32).astype(float) for key, v in sample_states(desc, args.states).items()}
    q, qd, u = s["q"], s["qd"], s["u"]
    n = q.shape[0]

    def err(got: np.ndarray, want: np.ndarray) -> float:
        return relative_error(np.asarray(got, dtype=float), want)

    def per_state(got: np.ndarray, want: np.ndarray) -> np.ndarray:
        return np.array([relative_error(np.asarray(got[i:i + 1], dtype=float), want[i:i + 1])
                         for i in range(n)])

    M = ref.mass_matrix(q)
    h = ref.nonlinear_effects(q, qd)
    qdd = ref.forward_dynamics(q, qd, u)
    dq, dqd = ref.inverse_dynamics_derivatives(q, qd, qdd)
    M_inv = np.linalg.inv(M)
    want = {"qdd": qdd, "dqdd_dq": -M_inv @ dq, "dqdd_dqd": -M_inv @ dqd, "M_inv": M_inv}
    cond = condition_numbers(M)
    print(f"{desc.name}: {desc.nq} joints, {n} states; cond(M) median {np.median(cond):.3g}, "
          f"max {np.max(cond):.3g}; u = {U:.3g}")

    fdd = k.forward_dynamics_derivatives(q, qd, u)
    kernel = {"qdd": k.forward_dynamics(q, qd, u), "dqdd_dq": fdd[0], "dqdd_dqd": fdd[1],
              "M_inv": fdd[2]}
    rounded = {key: w.astype(F32) for key, w in want.items()}
    Mr = M.astype(F32).astype(float)
    Mr_inv = np.linalg.inv(Mr)
    rhs = (u - h).astype(F32).astype(float)
    qdd_r = np.linalg.solve(Mr, rhs[..., None])[..., 0]
    dq_r, dqd_r = (x.astype(F32).astype(float)
                   for x in ref.inverse_dynamics_derivatives(q, qd, qdd_r.astype(F32)))
    exact_solve = {"qdd": qdd_r, "dqdd_dq": -Mr_inv @ dq_r, "dqdd_dqd": -Mr_inv @ dqd_r,
                   "M_inv": Mr_inv}
    eye = np.broadcast_to(np.eye(desc.nq), M.shape)
    float_solve = {"qdd": _chol32(M, rhs[..., None])[..., 0], "dqdd_dq": _chol32(M, -dq_r),
                   "dqdd_dqd": _chol32(M, -dqd_r), "M_inv": _chol32(M, eye)}
    Mk = np.asarray(k.mass_matrix(q), dtype=float)
    Mk_inv = np.linalg.inv(Mk)
    qdd_k = np.asarray(kernel["qdd"], dtype=float)
    dq_k, dqd_k = (np.asarray(x, dtype=float) for x in
                   k.inverse_dynamics_derivatives(q, qd, qdd_k.astype(F32)))
    hk = np.asarray(k.nonlinear_effects(q, qd), dtype=float)
    kernel_inputs = {"qdd": np.linalg.solve(Mk, (u - hk)[..., None])[..., 0],
                     "dqdd_dq": -Mk_inv @ dq_k, "dqdd_dqd": -Mk_inv @ dqd_k, "M_inv": Mk_inv}
    rows = (("kernel", kernel), ("rounded", rounded), ("inputs rounded, exact solve",
                                                        exact_solve),
            ("inputs rounded, float32 Cholesky", float_solve),
            ("kernel inputs, exact solve", kernel_inputs))
    print(f"{'max rel. error':<34}" + "".join(f"{key:>11}" for key in want))
    for label, got in rows:
        print(f"{label:<34}" + "".join(f"{err(got[key], w):>11.2e}" for key, w in want.items()))
    ratio = {key: per_state(kernel[key], w) / (U * cond) for key, w in want.items()}
    print(f"{'kernel error / (u cond(M)), max':<34}"
          + "".join(f"{np.max(r):>11.3f}" for r in ratio.values()))
    print(f"{'kernel error / (u cond(M)), median':<34}"
          + "".join(f"{np.median(r):>11.3f}" for r in ratio.values()))
    print(f"inputs of the kernel: mass_matrix {err(Mk, M):.2e}, nonlinear_effects "
          f"{err(hk, h):.2e}, inverse_dynamics_derivatives at the kernel's qdd "
          f"{err(dqd_k, ref.inverse_dynamics_derivatives(q, qd, qdd_k)[1]):.2e} (du/dqd)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
