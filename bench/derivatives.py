"""Operation counts of the derivative kernels, per route, against the inverse dynamics.

    pip install example-robot-data
    python bench/derivatives.py [--robots panda7 ur5 allegro] [--coriolis | --forward]

For each robot it builds the recursive formulation's expressions (no C compile) and
prints the CasADi SX operation count (after CSE, sin and cos hoisted, as emitted) of
inverse_dynamics, of each exact route to inverse_dynamics_derivatives and
computed_torque_derivatives (the one with the fewest is generated), and of
forward_dynamics_derivatives' routes (one expression: M's Cholesky factor, qdd = M^-1 (u -
h) and the derivatives at that qdd, CSE sharing what they have in common; its three solves
of nq right-hand sides, up to about 3 nq^3 multiply-adds for a chain, come on top),
beside what the two expressions it evaluated before cost apart (forward_dynamics' M and
h plus inverse_dynamics_derivatives; the factorisation and qdd's solve on top).
``--coriolis`` prints mass_matrix and each route to coriolis_matrix instead, with C's
count over the inverse dynamics'.
``--forward`` prints forward_dynamics' two routes (M's Cholesky solve, the articulated-body
algorithm; the one with fewer is generated), beside forward_dynamics_derivatives' chosen
route and the same graph with qdd from the articulated-body algorithm instead of M's factor
(the factor L is still needed for its solves). ``--parts``: where the body-local
recursions' operations go (C's and the ID derivatives', each plain and on its cheapest
frame variant): the diagonal alone, with the (descendant, ancestor) entries, and all,
beside the number of (body, ancestor) pairs.
A robot is a name of bench/perf.py's, an example's name (``arm3``) or a description's path.
Speed against Pinocchio is bench/perf.py's job.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _routes(ks: Any, name: str) -> str:
    """Each route's count, the generated one marked."""
    chosen = ks.op_count(name)
    return ", ".join(f"{k.split('(', 1)[1].rstrip(')')}: {v}" + (" (chosen)" if v == chosen else "")
                     for k, v in ks.operations[name].items() if "(" in k)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["panda7", "ur5", "allegro"])
    which = p.add_mutually_exclusive_group()
    which.add_argument("--coriolis", action="store_true",
                       help="the Coriolis matrix's routes instead of the derivatives'")
    which.add_argument("--forward", action="store_true",
                       help="forward_dynamics' routes, and qdd by the ABA in its derivatives")
    which.add_argument("--parts", action="store_true",
                       help="the body-local recursions' operations by kind of entry")
    args = p.parse_args(argv)
    from ctcgen.codegen.kernels import recursive_kernels

    if args.coriolis:
        return _coriolis(args.robots)
    if args.forward:
        return _forward(args.robots)
    if args.parts:
        return _parts(args.robots)

    names = frozenset({"inverse_dynamics", "mass_and_bias", "inverse_dynamics_derivatives",
                       "computed_torque_derivatives", "forward_dynamics_derivatives"})
    print("| robot (nq) | inverse_dynamics | inverse_dynamics_derivatives: routes | "
          "computed_torque_derivatives: routes | forward_dynamics_derivatives: routes | "
          "FD + ID derivatives apart | ID derivatives / ID | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for robot in args.robots:
        desc = description(robot)
        t0 = time.perf_counter()
        ks = recursive_kernels(desc, names=names)
        seconds = time.perf_counter() - t0
        print(f"| {robot} ({desc.nq}) | {ks.op_count('inverse_dynamics')} | "
              f"{_routes(ks, 'inverse_dynamics_derivatives')} | "
              f"{_routes(ks, 'computed_torque_derivatives')} | "
              f"{_routes(ks, 'forward_dynamics_derivatives')} | ", end="")
        n_id, n_dd = ks.op_count("inverse_dynamics"), ks.op_count("inverse_dynamics_derivatives")
        print(f"{ks.op_count('mass_and_bias') + n_dd} | {n_dd / n_id:.1f} | {seconds:.1f} |")
    return 0


def description(robot: str) -> Any:
    """bench/perf.py's robot of that name, else an example's (``arm3``), else a file."""
    import perf

    if robot in perf.ROBOTS:
        return perf.description(robot)
    from ctcgen.description import load_description

    example = Path(__file__).resolve().parent.parent / "examples" / f"{robot}.yaml"
    return load_description(example if example.exists() else Path(robot))


def _forward(robots: list[str]) -> int:
    import casadi as ca

    from ctcgen.codegen.functions import _derivative_routes
    from ctcgen.codegen.kernels import recursive_kernels
    from ctcgen.model.formulation import cheapest, cholesky_solve
    from ctcgen.model.recursive import RecursiveFormulation

    names = frozenset({"mass_and_bias", "forward_dynamics", "forward_dynamics_derivatives"})
    print("| robot (nq) | mass_and_bias | forward_dynamics: routes | "
          "forward_dynamics_derivatives (route) | the same, qdd by the ABA | seconds |")
    print("|---|---|---|---|---|---|")
    for robot in robots:
        desc = description(robot)
        t0 = time.perf_counter()
        ks = recursive_kernels(desc, names=names)
        chosen = ks.chosen["forward_dynamics_derivatives"].split("(", 1)[1].rstrip(")")
        f = RecursiveFormulation.of(desc)  # the same graph on fresh symbols
        x = {n: ca.SX.sym(n, desc.nq) for n in ("q", "qd", "qdd", "u")}
        q, qd = x["q"], x["qd"]
        L, _ = cholesky_solve(f.mass_matrix(q), x["u"] - f.nonlinear_effects(q, qd), f.parents)
        qdd, _ = f.forward_dynamics_aba(q, qd, x["u"])
        d = _derivative_routes(f, x, x["qdd"])[chosen]
        by_aba = cheapest([q, qd, x["u"]], ["q", "qd", "u"],
                          {"aba": (L, *ca.substitute(list(d), [x["qdd"]], [qdd]))})
        seconds = time.perf_counter() - t0
        print(f"| {robot} ({desc.nq}) | {ks.op_count('mass_and_bias')} | "
              f"{_routes(ks, 'forward_dynamics')} | "
              f"{ks.op_count('forward_dynamics_derivatives')} ({chosen}) | "
              f"{by_aba.operations['aba']} | {seconds:.1f} |", flush=True)
    return 0


def _coriolis(robots: list[str]) -> int:
    from ctcgen.codegen.kernels import recursive_kernels

    names = frozenset({"inverse_dynamics", "mass_matrix", "coriolis_matrix"})
    print("| robot (nq) | inverse_dynamics | mass_matrix | coriolis_matrix: routes | "
          "C / ID | seconds |")
    print("|---|---|---|---|---|---|")
    for robot in robots:
        desc = description(robot)
        t0 = time.perf_counter()
        ks = recursive_kernels(desc, names=names)
        seconds = time.perf_counter() - t0
        n_id, n_c = ks.op_count("inverse_dynamics"), ks.op_count("coriolis_matrix")
        print(f"| {robot} ({desc.nq}) | {n_id} | {ks.op_count('mass_matrix')} | "
              f"{_routes(ks, 'coriolis_matrix')} | {n_c / n_id:.1f} | {seconds:.1f} |")
    return 0


def _body_local(symmetric: bool, model: Any, ins: list[Any], meet: Any,
                relative: bool) -> tuple[Any, ...]:
    """C by coriolis_local (``symmetric``) or the ID derivatives by rnea_derivatives."""
    from ctcgen.model import recursive as rec

    if symmetric:
        return (rec.coriolis_local(model, *ins, meet, relative),)
    return rec.rnea_derivatives(model, *ins, meet)


def _parts(robots: list[str]) -> int:
    import casadi as ca

    from ctcgen.model import recursive as rec
    from ctcgen.model.formulation import cheapest

    print("| robot (nq) | pairs | function | variant | diagonal | + lower | all |")
    print("|---|---|---|---|---|---|---|")
    for robot in robots:
        desc = description(robot)
        model, n = rec.Model.of(desc), desc.nq
        q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
        parent = [b.parent for b in model.bodies]
        lower = []  # (descendant, ancestor)
        for i in range(n):
            k = parent[i]
            while k >= 0:
                lower.append((i, k))
                k = parent[k]
        for name, symmetric, ins in (("coriolis_matrix", True, [q, qd]),
                                     ("inverse_dynamics_derivatives", False, [q, qd, qdd])):
            variants = {"plain": _body_local(symmetric, model, ins, None, False)}
            variants.update({v: _body_local(symmetric, m, ins, meet, rel) for v, m, meet, rel
                             in rec.local_frames(model, symmetric)})
            names = ["q", "qd", "qdd"][:len(ins)]
            best = cheapest(ins, names, variants).name
            for variant in dict.fromkeys(["plain", best]):
                outs = variants[variant]
                parts = {
                    "diagonal": ca.vertcat(*[ca.diag(o) for o in outs]),
                    "lower": ca.vertcat(*[ca.diag(o) for o in outs],
                                        *[o[i, k] for o in outs for i, k in lower]),
                    "all": ca.vertcat(*[ca.vec(o) for o in outs])}
                c = cheapest(ins, names, parts).operations
                print(f"| {robot} ({n}) | {len(lower)} | {name} | {variant} | {c['diagonal']} | "
                      f"{c['lower'] - c['diagonal']} | {c['all']} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
