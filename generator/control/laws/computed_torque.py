"""The computed-torque law (eq. 2.10 of the note): its C function is the kernel table's
``computed_torque`` (ctcgen.codegen.functions), its numerics ctcgen.control.gains."""
from __future__ import annotations

from .law import Law

LAW = Law("computed_torque", "LAW_COMPUTED_TORQUE", 0, "computed_torque",
          "the computed-torque law (eq. 2.10 of the note)",
          call="g, q, qd, q_ref, qd_ref, qdd_ref, u")
