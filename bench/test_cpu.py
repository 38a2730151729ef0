"""Where the test suite's CPU time goes, per test file.

    CTCGEN_TEST_CPU=cpu.jsonl python -m pytest ...   # tests/conftest.py appends one line per test
    python bench/test_cpu.py cpu.jsonl [--top 15]

Prints each test file's CPU seconds (user + system of the pytest worker and the
compilers and subprocesses it waited for, summed over the workers), its share, its test
count, the kernel derivations and extension compiles its tests ran in-process (builds
in subprocesses are not counted) and its most expensive test, largest first, and the
total. CPU seconds, unlike wall
time, do not stretch when the machine is busy (the suite's budget: 25 CPU minutes).
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path)
    parser.add_argument("--top", type=int, default=0, help="the N most expensive tests too")
    args = parser.parse_args()
    rows = [json.loads(line) for line in args.log.read_text().splitlines() if line.strip()]
    per_file: dict[str, list[tuple[float, str]]] = defaultdict(list)
    builds: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in rows:
        name = r["test"].split("::")[0]
        per_file[name].append((r["cpu"], r["test"]))
        builds[name][0] += r.get("derives", 0)  # older logs have no counts
        builds[name][1] += r.get("compiles", 0)
    total = sum(r["cpu"] for r in rows)
    print(f"{'file':<36} {'CPU s':>8} {'share':>6} {'tests':>6} {'derive':>6} {'cc':>4}  "
          "most expensive test")
    for name, tests in sorted(per_file.items(), key=lambda kv: -sum(c for c, _ in kv[1])):
        cpu = sum(c for c, _ in tests)
        worst = max(tests)
        print(f"{name:<36} {cpu:8.1f} {100 * cpu / total:5.1f}% {len(tests):6d} "
              f"{builds[name][0]:6d} {builds[name][1]:4d}  "
              f"{worst[0]:.1f} s {worst[1].split('::', 1)[1]}")
    derives, compiles = (sum(b[i] for b in builds.values()) for i in (0, 1))
    print(f"{'total':<36} {total:8.1f}        {len(rows):6d} {derives:6d} {compiles:4d}  "
          f"({total / 60:.1f} CPU min)")
    if args.top:
        print()
        for cpu, test in sorted(((r["cpu"], r["test"]) for r in rows), reverse=True)[:args.top]:
            print(f"{cpu:8.1f}  {test}")


if __name__ == "__main__":
    main()
