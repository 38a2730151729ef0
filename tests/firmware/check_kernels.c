/* Evaluates a generated kernel at the states in states.h and prints every result, one
 * line per output, for the tests to compare with the host: on an emulated Cortex-M4
 * (QEMU, semihosting), under AddressSanitizer + UBSan, and under valgrind.
 * Build with -DROBOT=name -DREAL=double|float -include name.h (see tests/test_firmware.py). */
#include <stdio.h>

#include "states.h"

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define K(f) CAT(ROBOT, CAT(_, f))
#define N CAT(ROBOT_UPPER, _NQ)

static void print(const char *what, int i, const REAL *v, int n) {
  int k;
  printf("%s %d", what, i);
  for (k = 0; k < n; ++k) printf(" %.17g", (double)v[k]);
  printf("\n");
}

static REAL t[SIM_STEPS + 1], sq[(SIM_STEPS + 1) * N], sqd[(SIM_STEPS + 1) * N],
    su[(SIM_STEPS + 1) * N], r[(SIM_STEPS + 1) * N], z[(SIM_STEPS + 1) * N];

int main(void) {
  K(gains_t) g;
  K(sim_options_t) opt;
  /* nonzero constants (the examples have no uncertainty), as ROBUST in test_firmware.py */
  const K(robust_t) robust = {(REAL)0.25, (REAL)2, (REAL)0.5, (REAL)0.125, (REAL)0.3};
  REAL out[N * N];
  int i, k, rc = K(default_gains)(&g);
  for (i = 0; i < N_STATES; ++i) {
    rc |= K(computed_torque)(&g, Q[i], QD[i], Q_REF[i], QD_REF[i], QDD_REF[i], out);
    print("computed_torque", i, out, N);
    rc |= K(robust_torque)(&g, &robust, Q[i], QD[i], Q_REF[i], QD_REF[i], QDD_REF[i], out);
    print("robust_torque", i, out, N);
    rc |= K(inverse_dynamics)(Q[i], QD[i], QDD[i], out);
    print("inverse_dynamics", i, out, N);
    rc |= K(mass_matrix)(Q[i], out);
    print("mass_matrix", i, out, N * N);
    rc |= K(coriolis_matrix)(Q[i], QD[i], out);
    print("coriolis_matrix", i, out, N * N);
    rc |= K(gravity_vector)(Q[i], out);
    print("gravity_vector", i, out, N);
    rc |= K(forward_dynamics)(Q[i], QD[i], QDD[i], out);
    print("forward_dynamics", i, out, N);
  }
  /* a short closed loop: hold the first state's q_ref from the first state's q */
  for (k = 0; k <= SIM_STEPS; ++k)
    for (i = 0; i < N; ++i) { r[k * N + i] = Q_REF[0][i]; z[k * N + i] = 0; }
  opt.t0 = 0;
  opt.dt = (REAL)0.001;
  opt.n_steps = SIM_STEPS;
  opt.control_every = 1;
  opt.integrator = CAT(ROBOT_UPPER, _RK4);
  opt.saturate = 0;
  opt.plant = 0;
  opt.law = CAT(ROBOT_UPPER, _LAW_COMPUTED_TORQUE);
  opt.robust = 0;
  rc |= K(simulate)(&opt, &g, Q[0], QD[0], r, z, z, z, t, sq, sqd, su);
  print("simulate", 0, &sq[SIM_STEPS * N], N);
  printf("status %d\n", rc);
  return rc;
}
