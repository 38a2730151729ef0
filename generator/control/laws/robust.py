"""The robust computed-torque law (Spong's Lyapunov redesign, a boundary layer): its C
function is the kernel table's ``robust_torque``, its numerics ctcgen.control.robust."""
from __future__ import annotations

from .law import Law

LAW = Law("robust", "LAW_ROBUST", 1, "robust_torque",
          "the robust computed-torque law (Spong's Lyapunov redesign, a boundary layer)",
          call="g, opt->robust, q, qd, q_ref, qd_ref, qdd_ref, u", needs="opt->robust")
