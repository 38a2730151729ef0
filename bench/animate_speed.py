"""Render time of `ctcgen simulate --animate` (docs/simulation.md, "Animation").

    python bench/animate_speed.py [--seconds 10] [--fps 30]

Builds the pendulum of examples/pendulum.yaml (into a temporary folder), runs the note's
experiment (examples/pendulum_scenario.yaml) over --seconds of horizon, and renders it
at --fps, real time, as GIF and as HTML with ctcgen.animate; prints each one's frames,
wall time and size. The peer, in the same run: the same scene saved with matplotlib's
own PillowWriter (what FuncAnimation.save(..., writer="pillow") does), printed as the
ratio of its time to ours.
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import ctcgen
from ctcgen.commands import animate as anim
from ctcgen.commands.scenario import load_scenario
from ctcgen.description.loader import load_description

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--fps", type=int, default=30)
    args = p.parse_args()
    desc = load_description(ROOT / "examples" / "pendulum.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        ctcgen.build(ROOT / "examples" / "pendulum.yaml", Path(tmp) / "pendulum", force=True,
                     quiet=True)
        scenario = load_scenario(ROOT / "examples" / "pendulum_scenario.yaml", desc)
        scenario = dataclasses.replace(scenario, horizon=args.seconds)
        result = ctcgen.simulate(Path(tmp) / "pendulum", scenario, description=desc)
        anim.animate(result, desc, Path(tmp) / "warm.gif", fps=2)  # imports, fonts
        times = {}
        for ext in ("gif", "html"):
            out = Path(tmp) / f"pendulum.{ext}"
            start = time.perf_counter()
            n = anim.animate(result, desc, out, fps=args.fps)
            times[ext] = time.perf_counter() - start
            print(f"{ext:4}: {n} frames ({args.seconds:g} s at {args.fps} fps) in "
                  f"{times[ext]:.2f} s ({1e3 * times[ext] / n:.1f} ms/frame), "
                  f"{out.stat().st_size / 1e3:.0f} kB")
        from matplotlib import animation
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        idx = anim._sample_indices(result, args.fps, 1.0)
        scene = anim._Scene(desc, anim._frames(result, desc, idx), anim.VIEW, "pendulum")
        FigureCanvasAgg(scene.fig)  # matplotlib's own canvas (it redraws on draw_idle too)
        movie = animation.FuncAnimation(scene.fig, scene.show, frames=len(idx))
        out = Path(tmp) / "peer.gif"
        start = time.perf_counter()
        movie.save(out, writer=animation.PillowWriter(fps=args.fps), dpi=anim.FRAME_DPI)
        peer = time.perf_counter() - start
        print(f"peer: matplotlib PillowWriter {peer:.2f} s, {out.stat().st_size / 1e3:.0f} kB; "
              f"its time / ours (gif) = {peer / times['gif']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
