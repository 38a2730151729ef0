"""The composite adaptive law (Slotine-Li with a least-squares gain,
ctcgen.control.composite): its torque is the adaptive law's at pi_hat (the kernel
table's ``adaptive_torque``), its estimator step the kernel table's ``composite_update``
at each control period; its loop state pi_hat, P, F[Y_p], F[Y_r], F[u] and the previous
Y_r (NB^2 + 3 NQ NB + NB + NQ reals) lives in a loop of its own,
``NAME_simulate_composite`` (double builds only, as composite_update; the firmware
example leaves it out: NAME_NO_COMPOSITE)."""
from __future__ import annotations

from .law import Law

LAW = Law("composite", "LAW_COMPOSITE", 5, "composite_update",
          "the composite adaptive law (Slotine-Li's torque, a least-squares gain learning "
          "from the filtered prediction error; its loop is NAME_simulate_composite)",
          call="a, c, q, qd, q_ref, qd_ref, qdd_ref, u, pi_hat, P, Fp, Fr, Fu, Yr, "
               "pi_hat_next, P_next, Fp_next, Fr_next, Fu_next, Yr_next, e_p",
          state="composite")
