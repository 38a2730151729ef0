"""Kernel outputs at fixed states, to show that a refactoring changed no generated number.

    python bench/kernel_numbers.py --write numbers.npz            # before the change
    python bench/kernel_numbers.py --compare numbers.npz          # after: bitwise equal, or exit 1

Builds every example (double and float) and the URDF robots named by ``--urdf`` into a
temporary folder, evaluates every array function of the kernel at 64 seeded states
(``ctcgen.commands.verify.sample_states``) and stores the outputs. ``--compare`` demands bitwise
equality (NaN equal to NaN), function by function; a function that exists on only
one side is listed, not failed (a new kernel function is not a changed number).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from ctcgen.control.gains import Robust

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ("pendulum", "double_pendulum", "arm3", "hand")
#: The robust law's constants for robust_torque (the examples' own are zero).
ROBUST = Robust(0.25, 2.0, 0.5, 0.125, 0.3)


def outputs(kernel, desc) -> dict[str, np.ndarray]:
    from ctcgen.codegen.functions import TABLE
    from ctcgen.commands.verify import sample_states

    s = sample_states(desc, 64, seed=7)
    s = {k: v.astype(kernel.dtype) for k, v in s.items()}
    g = kernel.gains_from_settling_time(np.linspace(0.5, 2.0, desc.nq))
    out: dict[str, np.ndarray] = {"gains": np.concatenate([g.kp, g.kv])}
    for fn in TABLE:  # every array function of the table, each output by its name
        if fn.python != "array":
            continue
        structs = {"gains": g, "robust": ROBUST}  # nonzero constants: every branch
        value = getattr(kernel, fn.name)(*[structs.get(a.shape, s.get(a.name))
                                           for a in fn.inputs])
        values = value if isinstance(value, tuple) else (value,)
        for arg, v in zip(fn.outputs, values, strict=True):
            out[fn.name if len(values) == 1 else f"{fn.name}.{arg.name}"] = v
    n = 200
    t_ref = np.zeros((n + 1, desc.nq), dtype=kernel.dtype)
    q_ref = t_ref + s["q_ref"][0]
    try:
        _, q, qd, u = kernel.simulate(g, s["q"][0], s["qd"][0], q_ref, t_ref, t_ref,
                                      dt=1e-3)
        out["simulate"] = np.concatenate([q, qd, u], axis=1)
    except Exception as exc:  # noqa: BLE001 - a failing run is a number too
        out["simulate"] = np.array([float(getattr(exc, "code", -1))])
    return out


def collect(urdfs: list[str]) -> dict[str, np.ndarray]:
    import ctcgen

    found: dict[str, np.ndarray] = {}
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(ROOT / "examples" / f"{e}.yaml", p) for e in EXAMPLES
                for p in ("double", "float")]
        jobs += [(Path(u), "double") for u in urdfs]
        for path, precision in jobs:
            label = f"{path.stem}/{precision}"
            print(f"build {label}", file=sys.stderr, flush=True)
            out = Path(tmp) / label.replace("/", "_")
            ctcgen.build(path, out, precision=precision, force=True)
            kernel = ctcgen.load(out)
            desc = ctcgen.load_description(path)
            for name, value in outputs(kernel, desc).items():
                found[f"{label}/{name}"] = np.asarray(value)
    return found


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", metavar="NPZ")
    mode.add_argument("--compare", metavar="NPZ")
    ap.add_argument("--urdf", nargs="*", default=[], help="URDF files to add")
    args = ap.parse_args(argv)
    got = collect(args.urdf)
    if args.write:
        np.savez(args.write, **got)
        print(f"wrote {len(got)} arrays to {args.write}")
        return 0
    want = dict(np.load(args.compare))
    changed = [k for k in sorted(set(got) & set(want))
               if got[k].shape != want[k].shape or not np.array_equal(got[k], want[k],
                                                                       equal_nan=True)]
    for k in changed:
        diff = np.nanmax(np.abs(got[k] - want[k])) if got[k].shape == want[k].shape else "shape"
        print(f"CHANGED {k}: {diff}")
    for k in sorted(set(got) ^ set(want)):
        print(f"only in {'this run' if k in got else args.compare}: {k}")
    print(f"{len(set(got) & set(want)) - len(changed)} arrays bitwise equal, "
          f"{len(changed)} changed")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
