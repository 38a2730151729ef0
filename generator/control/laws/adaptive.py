"""The adaptive law (Slotine-Li): its C function is the kernel table's
``adaptive_torque``, its numerics ctcgen.control.adaptive; its estimates pi_hat are
extra state of the closed loop (``NAME_simulate_adaptive``)."""
from __future__ import annotations

from .law import Law

LAW = Law("adaptive", "LAW_ADAPTIVE", 2, "adaptive_torque",
          "the adaptive law (Slotine-Li, base parameters estimated on line; its loop is "
          "NAME_simulate_adaptive)",
          call="a, q, qd, q_ref, qd_ref, qdd_ref, pi_hat, u, pi_hat_dot", state="pi_hat")
