"""The settling the laws give, side by side: the note's pendulum scenario
(examples/pendulum.yaml + examples/pendulum_scenario.yaml) and arm3's default step
scenario, in the generated C loop (``ctcgen simulate --law ...``).

    python bench/laws.py            # prints one row per law and step (docs/control.md)

Each law runs with the description's settling times (the plain law's kp, kv; pd_gravity
and feedforward scale them by diag M(q_ref), ctcgen.control.laws).
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAWS = "computed_torque,pd_gravity,feedforward"
RUNS = (("pendulum", ["-s", "examples/pendulum_scenario.yaml"]), ("arm3", []))


def main() -> int:
    from ctcgen.cli.app import main as cli

    os.chdir(ROOT)
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in RUNS:
            out = Path(tmp) / f"{name}.json"
            rc = cli(["simulate", f"examples/{name}.yaml", *extra, "-o", str(Path(tmp) / name),
                      "--law", LAWS, "--json", str(out), "-q"])
            if rc:
                return rc
            summary = json.loads(out.read_text())
            print(f"== {name}" + (f" ({extra[1]})" if extra else " (default step scenario)"))
            print(f"{'law':16} {'joint':10} {'step at':>8} {'settled to 2 % in':>18} "
                  f"{'overshoot':>10}")
            for run in summary["laws"]:
                for j in run["joints"]:
                    for s in j["steps"]:
                        settled = (f"{s['settling_time']:.3f} s" if s["settled"]
                                   else "not settled")
                        print(f"{run['run']['law']:16} {j['name']:10} {s['t']:>6.2f} s "
                              f"{settled:>18} {s['overshoot_percent']:>9.2f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
