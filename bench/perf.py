"""Kernel speed against Pinocchio (its C++ library and its generated code), generation time,
and Python overhead.

    pip install pin example-robot-data cmeel-eigen [cmeel-cppad cmeel-cppadcodegen]
    python bench/perf.py [--robots panda7 panda ur5 allegro baxter talos] [--states 1000]
                         [--batches 31] [--clones all|avx|none] [--peers library,codegen]
                         [--source extension|portable|extension-unit]
                         [--work DIR] [--reuse-build] [--regenerate]

For each robot it builds our kernels (double, default flags), builds Pinocchio's model
from the same URDF in Python and serializes it, then compiles one C++ driver (g++ -O2)
that links Pinocchio from the pip wheel (`libpinocchio_default`, Eigen from cmeel-eigen)
and our generated C as the Python extension compiles and runs it (the translation units of
ctcgen.bindings.build.split_sources: NAME.c with the x86-64 speed-ups, its large functions
rewritten and cut into pieces by bindings/pieces.py, each unit compiled with the
extension's command, ctcgen.bindings.build.unit_command: Python's CFLAGS, -fPIC, then
-O2 -std=c99 -g0), evaluates both over the same pool of random states and prints ns/call
(median, min, max over batches) and our/Pinocchio ratios.

Peers (`--peers`, default both): `library`, Pinocchio's functions in libpinocchio_default;
`codegen`, the C that Pinocchio's own code generation writes (its CodeGenRNEA, CodeGenCRBA,
CodeGenABA, CodeGenRNEADerivatives and CodeGenABADerivatives classes on CppADCodeGen, from
cmeel-cppad and cmeel-cppadcodegen; bench/pinocchio_codegen.cpp), compiled with the flags
of ours (gcc -O2 -std=c99) and linked into the same driver. The driver checks the
generated code against the library at every state (1e-9 relative) before it times
anything. That code is kept per robot under --work (default build/perf) and made again
only when the model or the generator changed, or with --regenerate. Without the CppAD
headers the codegen peer is skipped with a one-line message.

Derivative kernels (NAME_inverse_dynamics_derivatives, NAME_forward_dynamics_derivatives,
NAME_computed_torque_derivatives) are timed where the build's manifest lists them, against
computeRNEADerivatives and computeABADerivatives and their generated code.

`--source portable` links the portable NAME.c instead (gcc -O2 -std=c99, no clones: what a
C or firmware user compiles); `--compare ext.json portable.json` then prints the quotient.
`--source extension-unit` links NAME_ext.c in one unit without the pieces' rewrite (what
this script timed before; the same numbers bit for bit).

On x86-64 that C carries AVX-512 and AVX clones of its expression code, one picked at load
time for the processor; `--clones avx` or `--clones none` times the others (the Pinocchio
wheel is what pip installs, whatever its build flags).

`panda7` is the Panda arm with its two finger joints made fixed (7 DOF). Pinocchio's
`crba` fills only the upper triangle of M; ours writes the full matrix (timed as is).
Our inverse dynamics and control law include the URDF's joint friction; Pinocchio has none.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ROBOTS = {
    "panda7": ("panda_description/urdf/panda.urdf", "independent", True),
    "panda": ("panda_description/urdf/panda.urdf", "independent", False),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "reject", False),
    "allegro": ("allegro_hand_description/urdf/allegro_right_hand.urdf", "reject", False),
    "baxter": ("baxter_description/urdf/baxter.urdf", "independent", False),
    "talos": ("talos_data/robots/talos_reduced.urdf", "independent", False),
}
DEFAULT_ROBOTS = ("panda7", "panda", "ur5", "allegro")
# Our side of a pair: function -> (lambda of the driver, define that compiles it in). The
# derivative kernels are timed only where the build's manifest lists them.
OURS = {
    "computed_torque": ("ct", None), "inverse_dynamics": ("id", None),
    "mass_matrix": ("mm", None), "gravity_vector": ("gv", None),
    "coriolis_matrix": ("cm", None), "forward_dynamics": ("fd", None),
    "nonlinear_effects": ("ne", None),
    "inverse_dynamics_derivatives": ("idd", "WITH_ID_DERIVATIVES"),
    "forward_dynamics_derivatives": ("fdd", "WITH_FD_DERIVATIVES"),
    "computed_torque_derivatives": ("ctd", "WITH_CT_DERIVATIVES"),
}
# Pinocchio's side: name -> (peer, lambda of the driver). "library": libpinocchio_default;
# "codegen": the C that Pinocchio's CodeGen classes generate (bench/pinocchio_codegen.cpp).
PEERS = {
    "rnea": ("library", "rnea"), "crba": ("library", "crba"),
    "crba_world": ("library", "crbaw"), "computeGeneralizedGravity": ("library", "grav"),
    "computeCoriolisMatrix": ("library", "cor"), "aba": ("library", "aba"),
    "aba_world": ("library", "abaw"), "nonLinearEffects": ("library", "nle"),
    "computeRNEADerivatives": ("library", "drnea"),
    "computeABADerivatives": ("library", "daba"),
    "aba_world+computeABADerivatives": ("library", "daba_after"),
    "CodeGenRNEA": ("codegen", "cg_rnea"), "CodeGenCRBA": ("codegen", "cg_crba"),
    "CodeGenABA": ("codegen", "cg_aba"),
    "CodeGenRNEADerivatives": ("codegen", "cg_drnea"),
    "CodeGenABADerivatives": ("codegen", "cg_daba"),
}
PAIRS = [  # (ours, Pinocchio's alternatives: the faster by median is the peer, target)
    # the library, targets of issue 5
    ("computed_torque", ["rnea"], 0.2), ("inverse_dynamics", ["rnea"], 0.2),
    ("mass_matrix", ["crba_world", "crba"], 0.3),
    ("gravity_vector", ["computeGeneralizedGravity"], 0.3),
    ("coriolis_matrix", ["computeCoriolisMatrix"], 0.2),
    ("forward_dynamics", ["aba_world", "aba"], 0.3),
    ("nonlinear_effects", ["nonLinearEffects"], None),
    # the library's derivatives, targets of issue 15 (computeABADerivatives: the overload
    # that runs its own passes, and aba (WORLD) followed by the one that reuses them)
    ("inverse_dynamics_derivatives", ["computeRNEADerivatives"], 0.15),
    ("forward_dynamics_derivatives",
     ["computeABADerivatives", "aba_world+computeABADerivatives"], 0.15),
    ("computed_torque_derivatives", ["computeRNEADerivatives"], None),
    # Pinocchio's generated code, targets of issue 15
    ("inverse_dynamics", ["CodeGenRNEA"], 0.6), ("mass_matrix", ["CodeGenCRBA"], 0.6),
    ("forward_dynamics", ["CodeGenABA"], 0.6),
    ("inverse_dynamics_derivatives", ["CodeGenRNEADerivatives"], 0.5),
    ("forward_dynamics_derivatives", ["CodeGenABADerivatives"], 0.5),
]

ORDER = list(OURS)  # the order of the rows in the tables



def fix_fingers(desc):
    """The Panda's finger joints made fixed: the 7-joint arm (joint indices renumbered,
    settling times cut to the arm's)."""
    joints, index = [], 0
    for j in desc.joints:
        if "finger" in j.name:
            joints.append(dataclasses.replace(j, type="fixed", index=-1))
        elif j.type != "fixed":
            joints.append(dataclasses.replace(j, index=index))
            index += 1
        else:
            joints.append(j)
    controller = dataclasses.replace(desc.controller,
                                     settling_time=desc.controller.settling_time[:index])
    return dataclasses.replace(desc, joints=tuple(joints), controller=controller)

def stats(ns: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(ns)), float(np.min(ns)), float(np.max(ns))


def speed_rows(batches_ns: dict[str, np.ndarray]) -> list[dict]:
    """Per pair the driver timed: our and Pinocchio's ns/call and the median of the
    per-batch ratios (batches were interleaved). Where Pinocchio has alternatives, the
    faster one (by median) is the peer."""
    rows = []
    for ours, peers, target in PAIRS:
        options = []
        for peer in peers:
            if f"{ours}/{peer}:ours" not in batches_ns:
                continue
            mine, theirs = batches_ns[f"{ours}/{peer}:ours"], batches_ns[f"{ours}/{peer}:peer"]
            options.append((float(np.median(theirs)), peer, mine, theirs))
        if not options:
            continue
        _, peer, mine, theirs = min(options, key=lambda o: o[0])
        rows.append({"ours": ours, "kind": PEERS[peer][0],
                     "peer": peer.replace("aba_world+", "aba (WORLD) + ").replace(
                         "_world", " (WORLD)"),
                     "ours_ns": stats(mine), "peer_ns": stats(theirs),
                     "ratio": float(np.median(mine / theirs)), "target": target,
                     "alternatives": {o[1]: o[0] for o in options}})
    return rows


def driver_pairs(ours_available: set[str], peers_available: set[str]) -> list[str]:
    """The driver's pair() calls for the pairs whose both sides are there."""
    calls = []
    for ours, peers, _ in PAIRS:
        if ours not in ours_available:
            continue
        for peer in peers:
            if peer in peers_available:
                calls.append(f'  pair("{ours}/{peer}", {OURS[ours][0]}, {PEERS[peer][1]}, '
                             "n, batches);")
    return calls

DRIVER = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <time.h>
#include <vector>
extern "C" {
#include "@NAME@.h"
#ifdef WITH_CODEGEN
/* The two types of CppADCodeGen's C (every generated file defines them the same way). */
typedef struct Array {
  void *data;
  unsigned long size;
  int sparse;
  const unsigned long *idx;
  unsigned long nnz;
} Array;
struct LangCAtomicFun {
  void *libModel;
  int (*forward)(void *libModel, int atomicIndex, int q, int p, const Array tx[], Array *ty);
  int (*reverse)(void *libModel, int atomicIndex, int p, const Array tx[], Array *px,
                 const Array py[]);
};
#define PINCG(f) void pincg_##f##_forward_zero(double const *const *in, double *const *out, \
                                                struct LangCAtomicFun atomicFun);
@PINCG_DECLS@
#endif
}
static volatile double sink;

/* The clock of the batches: this thread's CPU time (CLOCK_THREAD_CPUTIME_ID, the
 * default), which leaves out the time other processes hold the core (on a shared machine
 * a batch longer than a scheduler slice otherwise takes the others' slices too), or the
 * wall clock (CLOCK_MONOTONIC, argv[5] = "wall"). */
static clockid_t batch_clock = CLOCK_THREAD_CPUTIME_ID;
static double now_ns() {
  timespec t;
  clock_gettime(batch_clock, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}

/* Interleaves the batches of two functions (a, b, a, b, ...), after one warm-up pass of
 * each, so that a burst of machine noise hits both alike; prints every batch's ns per
 * call as "ID:ours t1 t2 ..." and "ID:peer t1 t2 ...". */
template <class F, class G> void pair(const char *id, F fa, G fb, int n, int batches) {
  std::vector<double> ta, tb;
  for (int b = -1; b < batches; ++b) {
    const double t0 = now_ns();
    for (int i = 0; i < n; ++i) fa(i);
    const double t1 = now_ns();
    for (int i = 0; i < n; ++i) fb(i);
    const double t2 = now_ns();
    if (b >= 0) {
      ta.push_back((t1 - t0) / n);
      tb.push_back((t2 - t1) / n);
    }
  }
  std::printf("%s:ours", id);
  for (double t : ta) std::printf(" %.3f", t);
  std::printf("\n%s:peer", id);
  for (double t : tb) std::printf(" %.3f", t);
  std::printf("\n");
}

/* Largest relative deviation ||got - ref||_inf / ||ref||_inf of one check over all
 * states; exits (status 3) at the first state beyond 1e-9. */
struct Check {
  const char *name;
  double worst = 0.0;
  void operator()(int state, const double *got, const double *ref, int size) {
    double diff = 0.0, scale = 0.0;
    for (int k = 0; k < size; ++k) {
      diff = std::max(diff, std::fabs(got[k] - ref[k]));
      scale = std::max(scale, std::fabs(ref[k]));
    }
    const double rel = scale > 0.0 ? diff / scale : diff;
    if (!(rel <= 1e-9)) {
      std::fprintf(stderr, "CHECK FAILED: %s at state %d: relative deviation %.3e > 1e-9 "
                   "(max |diff| %.3e, max |ref| %.3e)\n", name, state, rel, diff, scale);
      std::exit(3);
    }
    worst = std::max(worst, rel);
  }
  ~Check() { std::printf("#check %s %.3e\n", name, worst); }
};

int main(int argc, char **argv) {
  pinocchio::Model model;
  model.loadFromBinary(argv[1]);
  pinocchio::Data data(model);
  const int n = std::atoi(argv[3]), batches = std::atoi(argv[4]);
  if (argc > 5 && std::string(argv[5]) == "wall") batch_clock = CLOCK_MONOTONIC;
  const int nq = @NAME_UPPER@_NQ, pq = model.nq, nv = model.nv;
  std::ifstream in(argv[2], std::ios::binary);
  auto read = [&](int rows, int cols) {
    std::vector<double> v((size_t)rows * cols);
    in.read(reinterpret_cast<char *>(v.data()), v.size() * sizeof(double));
    return v;
  };
  std::vector<double> q = read(n, nq), qd = read(n, nq), qdd = read(n, nq), u = read(n, nq);
  std::vector<double> Q = read(n, pq), V = read(n, nv), A = read(n, nv), T = read(n, nv);
  std::vector<Eigen::VectorXd> Qs, Vs, As, Ts;
  for (int i = 0; i < n; ++i) {
    Qs.push_back(Eigen::Map<Eigen::VectorXd>(&Q[(size_t)i * pq], pq));
    Vs.push_back(Eigen::Map<Eigen::VectorXd>(&V[(size_t)i * nv], nv));
    As.push_back(Eigen::Map<Eigen::VectorXd>(&A[(size_t)i * nv], nv));
    Ts.push_back(Eigen::Map<Eigen::VectorXd>(&T[(size_t)i * nv], nv));
  }
  double out[nq * nq];
  std::vector<double> d1(nq * nq), d2(nq * nq), d3(nq * nq);
  (void)d1; (void)d2; (void)d3;
  @NAME@_gains_t g;
  @NAME@_default_gains(&g);
  auto ct = [&](int i) {
    @NAME@_computed_torque(&g, &q[i * nq], &qd[i * nq], &u[i * nq], &qd[i * nq], &qdd[i * nq], out);
    sink = out[0]; };
  auto id = [&](int i) {
    @NAME@_inverse_dynamics(&q[i * nq], &qd[i * nq], &qdd[i * nq], out); sink = out[0]; };
  auto mm = [&](int i) { @NAME@_mass_matrix(&q[i * nq], out); sink = out[0]; };
  auto gv = [&](int i) { @NAME@_gravity_vector(&q[i * nq], out); sink = out[0]; };
  auto cm = [&](int i) { @NAME@_coriolis_matrix(&q[i * nq], &qd[i * nq], out); sink = out[0]; };
  auto fd = [&](int i) {
    @NAME@_forward_dynamics(&q[i * nq], &qd[i * nq], &u[i * nq], out); sink = out[0]; };
  auto ne = [&](int i) { @NAME@_nonlinear_effects(&q[i * nq], &qd[i * nq], out); sink = out[0]; };
#ifdef WITH_ID_DERIVATIVES
  auto idd = [&](int i) {
    @NAME@_inverse_dynamics_derivatives(&q[i * nq], &qd[i * nq], &qdd[i * nq], d1.data(),
                                        d2.data());
    sink = d1[0]; };
#endif
#ifdef WITH_FD_DERIVATIVES
  auto fdd = [&](int i) {
    @NAME@_forward_dynamics_derivatives(&q[i * nq], &qd[i * nq], &u[i * nq], d1.data(),
                                        d2.data(), d3.data());
    sink = d1[0]; };
#endif
#ifdef WITH_CT_DERIVATIVES
  auto ctd = [&](int i) {
    @NAME@_computed_torque_derivatives(&g, &q[i * nq], &qd[i * nq], &u[i * nq], &qd[i * nq],
                                       &qdd[i * nq], d1.data(), d2.data());
    sink = d1[0]; };
#endif
  Eigen::MatrixXd Dq = Eigen::MatrixXd::Zero(nv, nv), Dv = Eigen::MatrixXd::Zero(nv, nv),
                  Da = Eigen::MatrixXd::Zero(nv, nv);
  auto rnea = [&](int i) { sink = pinocchio::rnea(model, data, Qs[i], Vs[i], As[i])[0]; };
  auto crba = [&](int i) { sink = pinocchio::crba(model, data, Qs[i])(0, 0); };
  auto crbaw = [&](int i) {
    sink = pinocchio::crba(model, data, Qs[i], pinocchio::Convention::WORLD)(0, 0); };
  auto grav = [&](int i) { sink = pinocchio::computeGeneralizedGravity(model, data, Qs[i])[0]; };
  auto cor = [&](int i) {
    sink = pinocchio::computeCoriolisMatrix(model, data, Qs[i], Vs[i])(0, 0); };
  auto aba = [&](int i) { sink = pinocchio::aba(model, data, Qs[i], Vs[i], Ts[i])[0]; };
  auto abaw = [&](int i) {
    sink = pinocchio::aba(model, data, Qs[i], Vs[i], Ts[i], pinocchio::Convention::WORLD)[0]; };
  auto nle = [&](int i) { sink = pinocchio::nonLinearEffects(model, data, Qs[i], Vs[i])[0]; };
  auto drnea = [&](int i) {
    pinocchio::computeRNEADerivatives(model, data, Qs[i], Vs[i], As[i], Dq, Dv, Da);
    sink = Dq(0, 0); };
  auto daba = [&](int i) {
    pinocchio::computeABADerivatives(model, data, Qs[i], Vs[i], Ts[i], Dq, Dv, Da);
    sink = Dq(0, 0); };
  auto daba_after = [&](int i) {  // the overload that reuses what aba (WORLD) left in data
    pinocchio::aba(model, data, Qs[i], Vs[i], Ts[i], pinocchio::Convention::WORLD);
    pinocchio::computeABADerivatives(model, data, Dq, Dv, Da);
    sink = Dq(0, 0); };
  (void)drnea; (void)daba; (void)daba_after;
  {  // the reuse overload against the plain one, so that its timing is of the same result
    Check check{"computeABADerivatives(model, data) after aba(WORLD)"};
    Eigen::MatrixXd ref(nv, 3 * nv), got(nv, 3 * nv);
    for (int i = 0; i < n; ++i) {
      daba(i);
      ref << Dq, Dv, Da;
      daba_after(i);
      got << Dq, Dv, Da;
      check(i, got.data(), ref.data(), 3 * nv * nv);
    }
  }
#ifdef WITH_CODEGEN
  /* Pinocchio's generated code takes one input array [q; v; a or tau], packed here once
   * per state (the packing is not timed), and is called through its C entry point. */
  const int nx = pq + 2 * nv;
  std::vector<double> XA((size_t)n * nx), XT((size_t)n * nx);
  for (int i = 0; i < n; ++i) {
    double *xa = &XA[(size_t)i * nx], *xt = &XT[(size_t)i * nx];
    std::copy(Qs[i].data(), Qs[i].data() + pq, xa);
    std::copy(Vs[i].data(), Vs[i].data() + nv, xa + pq);
    std::copy(As[i].data(), As[i].data() + nv, xa + pq + nv);
    std::copy(Qs[i].data(), Qs[i].data() + pq, xt);
    std::copy(Vs[i].data(), Vs[i].data() + nv, xt + pq);
    std::copy(Ts[i].data(), Ts[i].data() + nv, xt + pq + nv);
  }
  struct LangCAtomicFun atomic = {nullptr, nullptr, nullptr};
  std::vector<double> cg(3 * nv * nv);
  double *cgo[1] = {cg.data()};
  (void)atomic; (void)cgo;
  typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMatrix;
#ifdef PINCG_RNEA
  auto cg_rnea = [&](int i) {
    const double *x[1] = {&XA[(size_t)i * nx]};
    pincg_rnea_forward_zero(x, cgo, atomic); sink = cg[0]; };
  {
    Check check{"CodeGenRNEA vs rnea"};
    for (int i = 0; i < n; ++i) {
      cg_rnea(i);
      Eigen::VectorXd ref = pinocchio::rnea(model, data, Qs[i], Vs[i], As[i]);
      check(i, cg.data(), ref.data(), nv);
    }
  }
#endif
#ifdef PINCG_CRBA
  auto cg_crba = [&](int i) {
    const double *x[1] = {&Q[(size_t)i * pq]};
    pincg_crba_forward_zero(x, cgo, atomic); sink = cg[0]; };
  {
    Check check{"CodeGenCRBA vs crba (WORLD), upper triangle"};
    std::vector<double> ref(nv * (nv + 1) / 2);
    for (int i = 0; i < n; ++i) {
      cg_crba(i);
      pinocchio::crba(model, data, Qs[i], pinocchio::Convention::WORLD);
      for (int r = 0, k = 0; r < nv; ++r)
        for (int c = r; c < nv; ++c) ref[k++] = data.M(r, c);
      check(i, cg.data(), ref.data(), (int)ref.size());
    }
  }
#endif
#ifdef PINCG_ABA
  auto cg_aba = [&](int i) {
    const double *x[1] = {&XT[(size_t)i * nx]};
    pincg_aba_forward_zero(x, cgo, atomic); sink = cg[0]; };
  {
    Check check{"CodeGenABA vs aba"};
    for (int i = 0; i < n; ++i) {
      cg_aba(i);
      Eigen::VectorXd ref = pinocchio::aba(model, data, Qs[i], Vs[i], Ts[i]);
      check(i, cg.data(), ref.data(), nv);
    }
  }
#endif
#ifdef PINCG_RNEA_DERIVATIVES
  auto cg_drnea = [&](int i) {
    const double *x[1] = {&XA[(size_t)i * nx]};
    pincg_rnea_derivatives_forward_zero(x, cgo, atomic); sink = cg[0]; };
  {
    Check check{"CodeGenRNEADerivatives vs computeRNEADerivatives"};
    RowMatrix ref(nv, 3 * nv);
    for (int i = 0; i < n; ++i) {
      cg_drnea(i);
      drnea(i);
      /* dtau/da is M: computeRNEADerivatives writes its upper triangle only (the rest of Da
       * is what computeABADerivatives left there); the generated code has zeros below. */
      Da.triangularView<Eigen::StrictlyLower>().setZero();
      ref << Dq, Dv, Da;
      RowMatrix got(nv, 3 * nv);  // the generated code writes the three blocks one by one
      for (int b = 0; b < 3; ++b)
        got.middleCols(b * nv, nv) = Eigen::Map<RowMatrix>(&cg[(size_t)b * nv * nv], nv, nv);
      check(i, got.data(), ref.data(), 3 * nv * nv);
    }
  }
#endif
#ifdef PINCG_ABA_DERIVATIVES
  auto cg_daba = [&](int i) {
    const double *x[1] = {&XT[(size_t)i * nx]};
    pincg_aba_derivatives_forward_zero(x, cgo, atomic); sink = cg[0]; };
  {
    Check check{"CodeGenABADerivatives vs computeABADerivatives"};
    RowMatrix ref(nv, 3 * nv);
    for (int i = 0; i < n; ++i) {
      cg_daba(i);
      daba(i);
      ref << Dq, Dv, Da;
      RowMatrix got(nv, 3 * nv);
      for (int b = 0; b < 3; ++b)
        got.middleCols(b * nv, nv) = Eigen::Map<RowMatrix>(&cg[(size_t)b * nv * nv], nv, nv);
      check(i, got.data(), ref.data(), 3 * nv * nv);
    }
  }
#endif
#endif
  std::fflush(stdout);
@PAIRS@
  return 0;
}
"""


def robots_dir() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def cmeel_prefix() -> Path:
    dist = importlib.metadata.distribution("pin")
    return Path(str(dist.locate_file("cmeel.prefix")))


def description(robot: str):
    from ctcgen.description import load_description

    rel, mimic, arm_only = ROBOTS[robot]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        desc = load_description(robots_dir() / rel, mimic=mimic)
    if arm_only:  # the Panda's fingers made fixed: the 7-DOF arm
        desc = dataclasses.replace(fix_fingers(desc), name="panda7")
    return desc


def generation(robot: str, out: Path) -> dict[str, float]:
    """Stage times of a fresh build in a child process, and its peak memory (MB)."""
    code = (
        f"import json, sys, time; sys.path.insert(0, {str(ROOT)!r}); "
        f"sys.path.insert(0, {str(ROOT / 'bench')!r})\n"
        "from perf import description\n"
        "from ctcgen.pipeline.stages import Progress, build_description\n"
        f"t0 = time.perf_counter(); d = description({robot!r}); t1 = time.perf_counter()\n"
        f"p = Progress(quiet=True); build_description(d, {str(out)!r}, force=True, progress=p)\n"
        "import resource as r\n"
        "peak = max(r.getrusage(r.RUSAGE_SELF).ru_maxrss,"
        " r.getrusage(r.RUSAGE_CHILDREN).ru_maxrss) / 1024\n"
        "print(json.dumps({'describe': t1 - t0, **p.times, 'peak MB': peak}))\n")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    total = time.perf_counter() - start
    times = json.loads(proc.stdout.strip().splitlines()[-1])
    times["total (process)"] = total  # includes Python start-up and imports
    return times


def pin_states(model, desc, n: int, seed: int = 0):
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    lo = np.array([j.lower if np.isfinite(j.lower) else -np.pi for j in desc.actuated])
    hi = np.array([j.upper if np.isfinite(j.upper) else np.pi for j in desc.actuated])
    nq = desc.nq
    q, qd = rng.uniform(lo, hi, (n, nq)), rng.uniform(-2, 2, (n, nq))
    qdd, u = rng.uniform(-5, 5, (n, nq)), rng.uniform(-5, 5, (n, nq))
    names = list(model.names)
    joints = [model.joints[names.index(name)] for name in desc.joint_names]
    Q = np.tile(pin.neutral(model), (n, 1))
    V, A, T = (np.zeros((n, model.nv)) for _ in range(3))
    for i, jm in enumerate(joints):
        if jm.nq == 2:
            Q[:, jm.idx_q], Q[:, jm.idx_q + 1] = np.cos(q[:, i]), np.sin(q[:, i])
        else:
            Q[:, jm.idx_q] = q[:, i]
        V[:, jm.idx_v], A[:, jm.idx_v], T[:, jm.idx_v] = qd[:, i], qdd[:, i], u[:, i]
    return [q, qd, qdd, u, Q, V, A, T]


def pinocchio_model(robot: str, desc):
    import pinocchio as pin

    rel = ROBOTS[robot][0]
    model = pin.buildModelFromUrdf(str(robots_dir() / rel))
    if ROBOTS[robot][2]:  # lock the fingers at 0, as in our 7-DOF description
        fingers = [model.getJointId(n) for n in model.names if "finger" in n]
        model = pin.buildReducedModel(model, fingers, pin.neutral(model))
    return model


CLONES = {  # --clones: which of the extension C's x86-64 clones the C driver may pick
    "all": [], "avx": ["NO_AVX512"], "none": ["NO_TARGET_CLONES"]}
PIN_FLAGS = [  # what Pinocchio's CMake config gives its users (pinocchioTargets.cmake)
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
# Pinocchio's CodeGen classes: (name in bench/pinocchio_codegen.cpp, class)
CODEGEN = [("rnea", "CodeGenRNEA"), ("crba", "CodeGenCRBA"), ("aba", "CodeGenABA"),
           ("rnea_derivatives", "CodeGenRNEADerivatives"),
           ("aba_derivatives", "CodeGenABADerivatives")]
GENERATOR_SRC = ROOT / "bench" / "pinocchio_codegen.cpp"
GENERATOR_FLAGS = ["-O1", "-std=c++17", "-Wno-deprecated-declarations"]


def cppadcg_prefixes() -> list[Path] | None:
    """The cmeel prefixes of CppAD and CppADCodeGen, or None where either is missing."""
    found = []
    for dist_name, header in (("cmeel-cppad", "cppad/cppad.hpp"),
                              ("cmeel-cppadcodegen", "cppad/cg.hpp")):
        try:
            dist = importlib.metadata.distribution(dist_name)
        except importlib.metadata.PackageNotFoundError:
            return None
        prefix = Path(str(dist.locate_file("cmeel.prefix")))
        if not (prefix / "include" / header).is_file():
            return None
        found.append(prefix)
    return found


def run_parallel(commands: list[list[str]], jobs: int = 2) -> list[subprocess.CompletedProcess]:
    """Runs the commands, `jobs` at a time (the machine has two cores); results in order."""
    results: list[subprocess.CompletedProcess | None] = [None] * len(commands)
    running: list[tuple[int, subprocess.Popen]] = []
    pending = list(enumerate(commands))
    while pending or running:
        while pending and len(running) < jobs:
            k, cmd = pending.pop(0)
            running.append((k, subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                                stderr=subprocess.PIPE, text=True)))
        k, proc = running.pop(0)
        out, err = proc.communicate()
        results[k] = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    return [r for r in results if r is not None]


def codegen_generators(work: Path) -> tuple[dict[str, Path], dict[str, str], dict]:
    """The generator program (bench/pinocchio_codegen.cpp with all five CodeGen classes),
    built once per version of that file, Pinocchio, CppAD and CppADCodeGen and kept under
    WORK; if it does not build, one program per class, keeping those that do. Returns
    {name: executable}, {name: why it was left out}, and how the build went."""
    prefixes = cppadcg_prefixes()
    assert prefixes is not None
    pin = cmeel_prefix()
    versions = [importlib.metadata.version(d) for d in ("pin", "cmeel-cppad",
                                                        "cmeel-cppadcodegen")]
    key = hashlib.sha256("\n".join([GENERATOR_SRC.read_text(), *GENERATOR_FLAGS, *PIN_FLAGS,
                                    *versions]).encode()).hexdigest()[:16]
    folder = work / "pincg" / f"generator-{key}"
    stamp = folder / "build.json"
    if stamp.is_file():
        info = json.loads(stamp.read_text())
        return ({k: Path(v) for k, v in info["programs"].items()}, info["failed"],
                {**info, "cached": True})
    folder.mkdir(parents=True, exist_ok=True)
    includes = [f"-I{p / 'include'}" for p in (pin, *prefixes)] + [
        f"-I{pin / 'include' / 'eigen3'}"]
    libs = sorted({str(p / "lib") for p in (pin, *prefixes)})

    def command(names: list[str], exe: Path) -> list[str]:
        return ["g++", *GENERATOR_FLAGS, *PIN_FLAGS,
                *(f"-DPINCG_WITH_{n.upper()}" for n in names), *includes, str(GENERATOR_SRC),
                "-o", str(exe), *(f"-L{d}" for d in libs), "-lpinocchio_default",
                "-lboost_serialization", "-lcppad_lib", *(f"-Wl,-rpath,{d}" for d in libs)]

    print(f"building Pinocchio's code generator (once; kept in {folder}; minutes) ...",
          flush=True)
    start = time.perf_counter()
    names = [n for n, _ in CODEGEN]
    res = run_parallel([command(names, folder / "pincg_gen")])[0]
    programs, failed = {}, {}
    if res.returncode == 0:
        programs = dict.fromkeys(names, folder / "pincg_gen")
    else:
        print("  it does not build with all five classes; trying one program per class",
              flush=True)
        results = run_parallel([command([n], folder / f"pincg_gen_{n}") for n in names])
        for (n, cls), r in zip(CODEGEN, results):
            if r.returncode == 0:
                programs[n] = folder / f"pincg_gen_{n}"
            else:
                errors = [line for line in r.stderr.splitlines() if "error" in line]
                failed[n] = f"{cls} does not compile: {(errors or ['?'])[0][:300]}"
    info = {"programs": {k: str(v) for k, v in programs.items()}, "failed": failed,
            "seconds": time.perf_counter() - start, "flags": GENERATOR_FLAGS,
            "versions": dict(zip(("pin", "cmeel-cppad", "cmeel-cppadcodegen"), versions))}
    stamp.write_text(json.dumps(info, indent=2))
    return programs, failed, {**info, "cached": False}


def codegen_peer(robot: str, model_file: Path, work: Path, regenerate: bool) -> dict:
    """Pinocchio's generated C for one robot, compiled as ours is (gcc -O2 -std=c99), kept
    under WORK/pincg/ROBOT: regenerated only when the model, the generators or
    bench/pinocchio_codegen.cpp changed, or with --regenerate. Returns the objects, the
    functions it holds, and the times of the generation that made them."""
    exes, failed, build = codegen_generators(work)
    model_sha = hashlib.sha256(model_file.read_bytes()).hexdigest()
    key = hashlib.sha256(("\n".join([model_sha, *sorted(str(e) for e in exes.values())]))
                         .encode()).hexdigest()[:16]
    folder = work / "pincg" / robot
    stamp = folder / "peer.json"
    if not regenerate and stamp.is_file():
        info = json.loads(stamp.read_text())
        if info["key"] == key and all(Path(o).is_file() for o in info["objects"].values()):
            return {**info, "cached": True, "failed": failed, "generators": build}
    if folder.exists():
        shutil.rmtree(folder)
    src = folder / "src"
    src.mkdir(parents=True)
    names = list(exes)
    by_program: dict[Path, list[str]] = {}
    for name in names:
        by_program.setdefault(exes[name], []).append(name)
    start = time.perf_counter()
    generated = run_parallel([[str(exe), str(model_file), str(src), *algos]
                              for exe, algos in by_program.items()])
    generate = time.perf_counter() - start
    tape_and_emit = {}
    for res in generated:
        if res.returncode != 0:
            raise RuntimeError(f"Pinocchio's code generator failed:\n{res.stderr}")
        tape_and_emit.update({line.split()[0]: float(line.split()[1])
                              for line in res.stdout.splitlines()})
    sources = {name: src / name / f"pincg_{name}_forward_zero.c" for name in names}
    objects = {name: folder / f"pincg_{name}.o" for name in names}
    start = time.perf_counter()
    results = run_parallel([["gcc", "-O2", "-std=c99", "-c", str(sources[name]), "-o",
                             str(objects[name])] for name in names])
    compile_s = time.perf_counter() - start
    for name, res in zip(names, results):
        if res.returncode != 0:
            raise RuntimeError(f"gcc -O2 on Pinocchio's generated {name} failed:\n{res.stderr}")
    info = {"key": key, "objects": {k: str(v) for k, v in objects.items()},
            "generate": generate, "compile": compile_s,
            "tape_and_emit": tape_and_emit,
            "lines": {name: len(sources[name].read_text().splitlines()) for name in names}}
    stamp.write_text(json.dumps(info, indent=2))
    return {**info, "cached": False, "failed": failed, "generators": build}


SOURCES = ("extension", "portable", "extension-unit")


def ours_c(name: str, manifest: dict, out: Path, work: Path, source: str, clones: str
           ) -> list[str]:
    """Our C for the driver, compiled; the objects. ``source``:

    - ``extension``: what the Python extension runs: the translation units that
      ``ctcgen.bindings.build.split_sources`` makes of NAME.c (large functions rewritten and
      cut into pieces by bindings/pieces.py, barriers), each compiled with the command the
      extension's build gives it (``unit_command``: Python's CFLAGS, -fPIC, then
      $CTCGEN_CFLAGS or -O2 -std=c99 -g0), in parallel;
    - ``extension-unit``: the one-unit NAME_ext.c (``extension_source``: the same code
      without the pieces' rewrite) at gcc -O2 -std=c99, as this script compiled it before;
    - ``portable``: NAME.c alone at gcc -O2 -std=c99, what a C or firmware user compiles.

    ``clones`` (``CLONES``) adds its defines to the two extension variants."""
    from ctcgen.bindings.build import extension_source, extension_units, unit_command

    defines = [f"-D{name.upper()}_{d}" for d in CLONES[clones]]
    obj = work / f"{name}.o"
    if source == "portable":  # the file users copy, with the flags they would use
        subprocess.run(["gcc", "-O2", "-std=c99", "-c", str(out / f"{name}.c"), "-I", str(out),
                        "-o", str(obj)], check=True)
        return [str(obj)]
    if source == "extension-unit":
        ext = work / f"{name}_ext.c"  # the extension's C in one unit, without the rewrite
        ext.write_text(extension_source(manifest))
        subprocess.run(["gcc", "-O2", "-std=c99", *defines, "-c", str(ext), "-I", str(out),
                        "-o", str(obj)], check=True)
        return [str(obj)]
    units_dir = work / f"{name}_units"  # the extension's own units (NAME_sim.c left out)
    stamp = units_dir / "units.sha256"
    texts = {}
    with tempfile.TemporaryDirectory() as tmp:
        units = [u for u in extension_units(out, manifest, Path(tmp)) if u.parent == Path(tmp)]
        texts = {f.name: f.read_text() for f in Path(tmp).iterdir()}
    commands = [[*unit_command(units_dir / u.name, units_dir / f"{u.stem}.o", out), *defines]
                for u in units]
    key = hashlib.sha256(json.dumps([sorted(texts.items()), commands,
                                     (out / f"{name}.h").read_text()]).encode()).hexdigest()
    objs = [str(units_dir / f"{u.stem}.o") for u in units]
    if stamp.is_file() and stamp.read_text() == key and all(Path(o).is_file() for o in objs):
        return objs  # the same units, compiled the same way: kept from an earlier run
    shutil.rmtree(units_dir, ignore_errors=True)
    units_dir.mkdir(parents=True)
    for rel, text in texts.items():
        (units_dir / rel).write_text(text)
    for unit, res in zip(units, run_parallel(commands)):
        if res.returncode != 0:
            raise RuntimeError(f"compiling {unit.name} as the extension does failed:\n"
                               f"{res.stderr[-2000:]}")
    stamp.write_text(key)
    return objs


def kernel_speed(robot: str, desc, out: Path, n: int, batches: int, work: Path,
                 clones: str = "all", peers: tuple[str, ...] = ("library",),
                 regenerate: bool = False, source: str = "extension", clock: str = "cpu",
                 ) -> tuple[dict[str, np.ndarray], dict]:
    """Batches of every pair (ours against each peer asked for), and what the driver
    checked and how the codegen peer was made. ``source``: which C of ours the driver
    links: ``extension`` (NAME_ext.c, what the Python extension compiles) or ``portable``
    (NAME.c as a C or firmware user compiles it: gcc -O2 -std=c99, nothing else); see
    :func:`ours_c`."""
    model = pinocchio_model(robot, desc)
    model_file = work / f"{robot}.bin"
    model.saveToBinary(str(model_file))
    states = work / f"{robot}.states"
    with open(states, "wb") as fh:
        fh.writelines(np.ascontiguousarray(a, dtype=np.float64).tobytes()
                      for a in pin_states(model, desc, n))
    name = desc.name
    manifest = json.loads((out / "manifest.json").read_text())
    ours = {f["name"] for f in manifest["functions"]} & set(OURS)
    available = {p for p, (kind, _) in PEERS.items() if kind == "library"} \
        if "library" in peers else set()
    defines = [f"-D{OURS[f][1]}" for f in sorted(ours) if OURS[f][1]]
    objects: list[str] = []
    info: dict = {}
    if "codegen" in peers:
        info["codegen"] = cg = codegen_peer(robot, model_file, work, regenerate)
        made = set(cg["objects"])
        available |= {cls for cname, cls in CODEGEN if cname in made}
        defines += ["-DWITH_CODEGEN", *(f"-DPINCG_{c.upper()}" for c in sorted(made))]
        objects = list(cg["objects"].values())
    decls = "\n".join(f"PINCG({c})" for c, _ in CODEGEN if f"-DPINCG_{c.upper()}" in defines)
    src = work / f"driver_{robot}.cpp"
    src.write_text(DRIVER.replace("@NAME@", name).replace("@NAME_UPPER@", name.upper())
                   .replace("@PINCG_DECLS@", decls)
                   .replace("@PAIRS@", "\n".join(driver_pairs(ours, available))))
    prefix = cmeel_prefix()
    ours_objects = ours_c(name, manifest, out, work, source, clones)
    exe = work / f"driver_{robot}"
    driver_obj = work / f"driver_{robot}.o"
    compile_cmd = ["g++", "-O2", "-std=c++17", "-Wno-deprecated-declarations",
                   "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", *PIN_FLAGS, *defines,
                   f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}",
                   f"-I{out}", "-c", str(src), "-o", str(driver_obj)]
    # the driver's object is kept while its source, flags and our header are the same
    # (e.g. from one --source to the next)
    key = hashlib.sha256("\0".join([*compile_cmd, src.read_text(),
                                    (out / f"{name}.h").read_text()]).encode()).hexdigest()
    stamp = work / f"driver_{robot}.o.sha256"
    if not (driver_obj.exists() and stamp.exists() and stamp.read_text() == key):
        subprocess.run(compile_cmd, check=True)
        stamp.write_text(key)
    subprocess.run(["g++", str(driver_obj), *ours_objects, *objects, "-o", str(exe),
                    f"-L{prefix / 'lib'}", "-lpinocchio_default", "-lboost_serialization",
                    f"-Wl,-rpath,{prefix / 'lib'}"], check=True)
    proc = subprocess.run([str(exe), str(model_file), str(states), str(n), str(batches),
                           clock],
                          check=False, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{robot}: the driver failed (status {proc.returncode}):\n"
                         f"{proc.stderr}{proc.stdout[-2000:]}")
    batches_ns, checks = {}, {}
    for line in proc.stdout.splitlines():
        if line.startswith("#check "):
            what, worst = line[len("#check "):].rsplit(" ", 1)
            checks[what] = float(worst)
            continue
        key, *values = line.split()
        batches_ns[key] = np.array([float(v) for v in values])
    info["checks"] = checks
    return batches_ns, info


def python_overhead(out: Path, batch: int = 100_000) -> dict[str, float]:
    """One computed_torque call through the Python kernel (the numpy method, and a
    call bound to fixed arrays with ``Kernel.bind``), and a batch of ``batch`` states
    through it, against the C loop over the same states (same process)."""
    import timeit

    import ctcgen

    k = ctcgen.load(out)
    g = k.default_gains()
    rng = np.random.default_rng(0)
    x = [rng.uniform(-1, 1, k.nq) for _ in range(5)]
    reps = 20000
    single = min(timeit.repeat(lambda: k.computed_torque(g, *x), number=reps, repeat=5)) / reps
    bound = k.bind("computed_torque", g, *x)
    bound_call = min(timeit.repeat(bound, number=reps, repeat=5)) / reps
    X = [np.ascontiguousarray(rng.uniform(-1, 1, (batch, k.nq))) for _ in range(5)]
    U = np.empty((batch, k.nq))
    ffi, lib = k._ffi, k._lib
    gs = k._gains_struct(g)
    ptrs = [ffi.from_buffer("double[]", a) for a in X]
    out_ptr = ffi.from_buffer("double[]", U, require_writable=True)
    fn = getattr(lib, f"{k.name}_batch_computed_torque")
    c_loop = min(timeit.repeat(lambda: fn(batch, gs, *ptrs, out_ptr), number=1, repeat=7))
    py_batch = min(timeit.repeat(lambda: k.computed_torque(g, *X), number=1, repeat=7))
    bufs = [ffi.from_buffer("double[]", a) for a in x]
    u = np.empty(k.nq)
    ub = ffi.from_buffer("double[]", u, require_writable=True)
    raw_fn = getattr(lib, f"{k.name}_computed_torque")
    raw = min(timeit.repeat(lambda: raw_fn(gs, *bufs, ub), number=reps, repeat=5)) / reps
    return {"Kernel.computed_torque single call [us]": single * 1e6,
            "Kernel.bind('computed_torque', ...) call [us]": bound_call * 1e6,
            "raw cffi lib call [us]": raw * 1e6,
            "batch via Kernel [ms]": py_batch * 1e3,
            "C loop [ms]": c_loop * 1e3, "batch / C loop": py_batch / c_loop}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=list(DEFAULT_ROBOTS), choices=list(ROBOTS),
                   help="default: %(default)s (baxter, 19 joints, and talos, 32, on request: "
                        "their builds take minutes)")
    p.add_argument("--states", type=int, default=1000, help="pool of random states")
    p.add_argument("--batches", type=int, default=31, help="timed passes over the pool")
    p.add_argument("--clones", choices=list(CLONES), default="all",
                   help="x86-64 clones of our expression code the driver may pick: all "
                        "(default), avx (no AVX-512), none (baseline x86-64 only)")
    p.add_argument("--source", default="extension",
                   help="our C in the driver: extension (default: the Python extension's "
                        "translation units, large functions in pieces, compiled with its "
                        "flags: what the extension runs), portable (NAME.c alone, gcc -O2 "
                        "-std=c99, as a C or firmware user compiles it) or extension-unit "
                        "(NAME_ext.c in one unit, without the pieces' rewrite, -O2 -std=c99); "
                        "comma-separated (e.g. extension,portable) times each, one after the "
                        "other on the same build, and writes --json STEM-SOURCE.json for each")
    p.add_argument("--peers", default="library,codegen",
                   help="comma-separated: library (libpinocchio_default), codegen (the C "
                        "of Pinocchio's CodeGen classes; needs cmeel-cppad and "
                        "cmeel-cppadcodegen). Default: both where available")
    p.add_argument("--work", default=str(ROOT / "build" / "perf"),
                   help="work folder; Pinocchio's generated code is kept there per robot "
                        "(default: build/perf)")
    p.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                   help="what a batch's time is: cpu (default), the driver thread's CPU time, "
                        "which leaves out what other processes take of the core; wall, the "
                        "monotonic clock (as before issue 28's re-timing)")
    p.add_argument("--reuse-build", action="store_true",
                   help="time the build already in --work (made by an earlier run of this "
                        "script) instead of building the robot afresh: a second run of the "
                        "same code without its minutes of build")
    p.add_argument("--regenerate", action="store_true",
                   help="regenerate Pinocchio's code even where it is kept in --work")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--markdown", help="also write the tables of docs/performance.md here")
    p.add_argument("--compare", nargs="+", metavar="JSON",
                   help="print only a table of the ratios in these --json results side by "
                        "side (e.g. one run per --clones) and exit")
    p.add_argument("--merge", nargs="+", metavar="JSON",
                   help="write only --markdown (and --json) for these --json results, "
                        "robots of separate runs together, and exit")
    args = p.parse_args()
    if args.compare:
        print(compare([json.loads(Path(f).read_text()) for f in args.compare]))
        return 0
    if args.merge:
        merged: dict = {}
        for f in args.merge:
            merged.update(json.loads(Path(f).read_text()))
        if args.json:
            Path(args.json).write_text(json.dumps(merged, indent=2))
        if args.markdown:
            Path(args.markdown).write_text(markdown(merged))
        return 0
    peers = tuple(x.strip() for x in args.peers.split(",") if x.strip())
    unknown = set(peers) - {"library", "codegen"}
    if unknown:
        p.error(f"--peers: unknown {', '.join(sorted(unknown))} (library, codegen)")
    if "codegen" in peers and cppadcg_prefixes() is None:
        print("codegen peer skipped: the CppAD/CppADCodeGen headers are not installed "
              "(pip install cmeel-cppad cmeel-cppadcodegen)")
        peers = tuple(x for x in peers if x != "codegen")
    sources = [x.strip() for x in args.source.split(",") if x.strip()]
    if not sources or set(sources) - set(SOURCES):
        p.error(f"--source: {args.source!r}: comma-separated, of {', '.join(SOURCES)}")
    work = Path(args.work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    by_source: dict[str, dict] = {source: {} for source in sources}
    for robot in args.robots:
        desc = description(robot)
        out = work / desc.name
        stamp = out / "perf_generation.json"  # the stage times of the build in out
        if args.reuse_build and stamp.is_file() and (out / "manifest.json").is_file():
            gen = json.loads(stamp.read_text())
            print(f"{robot}: the build in {out} reused (--reuse-build); its generation times "
                  "are those of the run that made it")
        else:
            gen = generation(robot, out)
            stamp.write_text(json.dumps(gen))
        manifest = json.loads((out / "manifest.json").read_text())
        ops = {f["name"]: f["operations_by_formulation"] for f in manifest["functions"]
               if f["operations"] is not None}
        for source in sources:
            batches_ns, info = kernel_speed(robot, desc, out, args.states, args.batches,
                                            work, args.clones, peers, args.regenerate, source,
                                            args.clock)
            results = by_source[source]
            results[robot] = {"nq": desc.nq, "generation": gen, "operations": ops,
                              "speed": speed_rows(batches_ns), "clones": args.clones,
                              "source": source, "peers": list(peers), "clock": args.clock,
                              "states": args.states, "batches": args.batches, **info}
            if desc.nq == 7:
                results[robot]["python"] = python_overhead(out)
            print(f"\n# --source {source}")
            print_robot(robot, results[robot])
    for source, results in by_source.items():
        if args.json:
            path = Path(args.json)
            if len(sources) > 1:
                path = path.with_name(f"{path.stem}-{source}{path.suffix}")
            path.write_text(json.dumps(results, indent=2))
        if args.markdown:
            Path(args.markdown).write_text(markdown(results))
    return 0


def markdown(results: dict) -> str:
    """The measured tables, as they appear in docs/performance.md."""
    clones = {r["clones"] for r in results.values()}
    out = [f"### Kernel speed (`--clones {', '.join(sorted(clones))}`)", "",
           "ns per call: median (min-max) over interleaved batches; ratio: median of the "
           "per-batch ratios ours / Pinocchio; min ratio: fastest batch over fastest "
           "batch (the figure least disturbed by other load on the machine); peer: "
           "Pinocchio's library (`libpinocchio_default`) or the C its CodeGen classes "
           "generate (codegen, gcc -O2).", "",
           "| robot | ours | ns | peer | Pinocchio | ns | ratio | min ratio | target |",
           "|---|---|---:|---|---|---:|---:|---:|---|"]
    for robot, r in results.items():
        for row in sorted(r["speed"], key=lambda row: ORDER.index(row["ours"])):
            a, b, target = row["ours_ns"], row["peer_ns"], row["target"]
            verdict = "" if target is None else (
                f"<= {target} met" if row["ratio"] <= target else f"<= {target} **missed**")
            out.append(f"| {robot} ({r['nq']}) | {row['ours']} | {a[0]:.0f} ({a[1]:.0f}-"
                       f"{a[2]:.0f}) | {row.get('kind', 'library')} | {row['peer']} | "
                       f"{b[0]:.0f} ({b[1]:.0f}-{b[2]:.0f}) | {row['ratio']:.3f} | "
                       f"{a[1] / b[1]:.3f} | {verdict} |")
    out += ["", "Where Pinocchio's library offers alternatives, each was timed (median ns); "
                "the faster is the peer above:", "", "| robot | function | alternatives |",
            "|---|---|---|"]
    for robot, r in results.items():
        for row in r["speed"]:
            if len(row["alternatives"]) > 1:
                shown = ", ".join(f"{k.replace('aba_world+', 'aba (WORLD) + ')}: {v:.0f}"
                                  for k, v in row["alternatives"].items())
                out.append(f"| {robot} | {row['ours']} | {shown} |")
    codegen = {robot: r["codegen"] for robot, r in results.items() if "codegen" in r}
    if codegen:
        out += ["", "### Pinocchio's generated code: how long it took to make", "",
                "Seconds of wall time (two jobs at a time): the CodeGen classes taping and "
                "writing C, then gcc -O2 -std=c99 on it; lines of C per function.", "",
                "| robot | generate | compile | lines of C | made in this run |",
                "|---|---:|---:|---|---|"]
        for robot, cg in codegen.items():
            lines = ", ".join(f"{k}: {v}" for k, v in cg["lines"].items())
            out.append(f"| {robot} | {cg['generate']:.2f} | {cg['compile']:.2f} | {lines} | "
                       f"{'no (kept from an earlier run)' if cg['cached'] else 'yes'} |")
        build = next(iter(codegen.values()))["generators"]
        out += ["", f"The generator program, built once and kept (g++ "
                    f"{' '.join(build['flags'])}, all five CodeGen classes): "
                    f"{build['seconds']:.0f} s."]
        failed = next(iter(codegen.values()))["failed"]
        out += [f"Left out: {v}" for v in failed.values()]
    checks = {robot: r.get("checks", {}) for robot, r in results.items()}
    if any(checks.values()):
        out += ["", "Largest relative deviation (inf-norm) over the states, checked before "
                    "timing (limit 1e-9):", "", "| robot | check | deviation |",
                "|---|---|---:|"]
        for robot, c in checks.items():
            out += [f"| {robot} | {k} | {v:.1e} |" for k, v in c.items()]
    out += ["", "### Generation: seconds per stage (`ctcgen build`, fresh, in a child process)",
            "", "| robot | describe | recursive | generate | compile | total (process) | "
                "peak memory |", "|---|---:|---:|---:|---:|---:|---:|"]
    for robot, r in results.items():
        g = r["generation"]
        out.append(f"| {robot} | {g['describe']:.2f} | {g['recursive']:.2f} | "
                   f"{g['generate']:.2f} | {g['compile']:.2f} | {g['total (process)']:.2f} | "
                   f"{g['peak MB']:.0f} MB |")
    out += ["", "### Operation counts (CasADi SX instructions after CSE), per formulation built",
            "", "| robot | function | operations |", "|---|---|---|"]
    for robot, r in results.items():
        for fn, counts in r["operations"].items():
            shown = ", ".join(f"{k}: {v}" for k, v in counts.items())
            out.append(f"| {robot} | {fn} | {shown} |")
    for robot, r in results.items():
        if "python" in r:
            out += ["", f"### Python ({robot}, computed_torque)", "",
                    "| measure | value |", "|---|---:|"]
            out += [f"| {k} | {v:.3f} |" for k, v in r["python"].items()]
    return "\n".join(out) + "\n"


def compare(runs: list[dict]) -> str:
    """Markdown: per robot, function and peer, the ratio ours / Pinocchio of each run;
    with two runs, also the second's time over the first's (the quotient of their
    ratios, e.g. ``--source portable`` over ``--source extension``, and of our fastest
    batches)."""
    def name(run: dict) -> str:
        first = next(iter(run.values()))
        source = first.get("source", "extension")
        return f"`--clones {first['clones']}`" + ("" if source == "extension" else f" {source}")

    names = [name(r) for r in runs] + (["second / first", "second / first (fastest batches)"]
                                       if len(runs) == 2 else [])
    out = ["| robot | function | peer | " + " | ".join(names) + " | target |",
           "|---|---|---|" + "---:|" * len(names) + "---|"]

    def rows(run: dict, robot: str) -> dict:
        return {(row["ours"], row.get("kind", "library")): row for row in run[robot]["speed"]}

    for robot in runs[0]:
        for (ours, kind), row in rows(runs[0], robot).items():
            if row["target"] is None:
                continue
            ratios = [rows(r, robot).get((ours, kind)) for r in runs]
            shown = [f"{x['ratio']:.3f}" if x else "-" for x in ratios]
            if len(runs) == 2:  # the quotient of the ratios, and of our fastest batches
                both = ratios[0] and ratios[1]
                shown.append(f"{ratios[1]['ratio'] / ratios[0]['ratio']:.2f}" if both else "-")
                shown.append(f"{ratios[1]['ours_ns'][1] / ratios[0]['ours_ns'][1]:.2f}"
                             if both else "-")
            out.append(f"| {robot} | {ours} | {kind} | " + " | ".join(shown)
                       + f" | <= {row['target']} |")
    return "\n".join(out)


def print_robot(robot: str, r: dict) -> None:
    print(f"\n## {robot} ({r['nq']} joints)")
    gen = r["generation"]
    print("generation: " + ", ".join(f"{k} {v:.2f} s" if k != "peak MB" else f"peak {v:.0f} MB"
                                      for k, v in gen.items()))
    if "codegen" in r:
        cg = r["codegen"]
        print(f"Pinocchio's generated code: generate {cg['generate']:.2f} s, compile (gcc -O2) "
              f"{cg['compile']:.2f} s" + (" (kept from an earlier run)" if cg["cached"] else "")
              + "; " + ", ".join(f"{k} {v} lines" for k, v in cg["lines"].items()))
        for why in cg["failed"].values():
            print(f"  left out: {why}")
    for what, worst in r.get("checks", {}).items():
        print(f"checked: {what}: max relative deviation {worst:.1e}")
    print(f"{'ours':<29} {'ns (med/min/max)':>22}  {'Pinocchio':<34} {'ns (med/min/max)':>22}"
          f"  {'ratio':>6}  target")
    for row in sorted(r["speed"], key=lambda row: ORDER.index(row["ours"])):
        a, b, target = row["ours_ns"], row["peer_ns"], row["target"]
        flag = "" if target is None else ("ok" if row["ratio"] <= target else "MISSED")
        tgt = "" if target is None else f"<= {target}"
        peer = f"{row['kind']}: {row['peer']}"
        print(f"{row['ours']:<29} {a[0]:>8.1f} {a[1]:>6.1f} {a[2]:>6.1f}  {peer:<34} "
              f"{b[0]:>8.1f} {b[1]:>6.1f} {b[2]:>6.1f}  {row['ratio']:>6.3f}  {tgt} {flag}")
    print("operations (per formulation built): " + "; ".join(
        f"{k} {'/'.join(f'{f}={n}' for f, n in v.items())}" for k, v in r["operations"].items()))
    if "python" in r:
        print("python: " + ", ".join(f"{k} {v:.3f}" for k, v in r["python"].items()))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
