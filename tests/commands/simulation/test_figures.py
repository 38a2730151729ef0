"""ctcgen.commands.simulation.figures: the simulation's figure (issue 12, section 7); the
summary's wording and JSON in test_summary.py.

The tests run on synthetic results (helpers.synthetic_result: the note's critically
damped error curve, no compiler needed), so that 16 joints cost nothing.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ctcgen.commands.scenario import Disturbance
from ctcgen.commands.simulation.figures import figure, plot
from ctcgen.commands.simulation.summary import summary_lines

from helpers import png_size, require, synthetic_result

require("matplotlib")


def _axes(fig, joint: str, what: str):
    (ax,) = [a for a in fig.axes if a.get_label() == f"{joint}:{what}"]
    return ax


@pytest.mark.parametrize("nq, cols", [(1, 1), (4, 4), (5, 3), (9, 3), (16, 4)])
def test_plot_is_a_grid_of_legible_size(tmp_path: Path, nq: int, cols: int) -> None:
    """Today's one-column-per-joint figure was 5445 px wide for 9 joints, 9680 px for 16."""
    res = synthetic_result(nq)
    png = tmp_path / "p.png"
    plot(res, png, "test")
    width, height = png_size(png)
    assert 600 <= width <= 2400 and 500 <= height <= 2400, (width, height)
    fig = figure(res)
    lefts = {round(_axes(fig, f"j{i}", "position").get_position().x0, 3) for i in range(nq)}
    assert len(lefts) == cols <= 4
    # every joint's panel keeps a readable width (not squeezed to fit)
    for i in range(nq):
        box = _axes(fig, f"j{i}", "error").get_window_extent()
        assert box.width >= 250 and box.height >= 60, (i, box)
    sizes = [t.get_fontsize() for ax in fig.axes for t in ax.get_yticklabels()]
    assert min(sizes) >= 8


def test_disturbance_is_shaded_only_on_its_joint() -> None:
    res = synthetic_result(3, disturbances=(Disturbance(1, 0.8, 0.9, 2.0),))
    fig = figure(res)
    for i in range(3):
        for what in ("position", "error", "effort"):
            spans = [p for p in _axes(fig, f"j{i}", what).patches
                     if p.get_gid() == "disturbance"]
            assert len(spans) == (1 if i == 1 else 0), (i, what)
            for p in spans:
                x = p.get_path().transformed(p.get_patch_transform()).vertices[:, 0]
                assert min(x) == pytest.approx(0.8) and max(x) == pytest.approx(0.9)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "disturbance" in legend


def test_settling_band_and_step_times_are_drawn() -> None:
    """Band: q_ref +- threshold x the step from each step to the next (or the end)."""
    res = synthetic_result(2, threshold=0.05, steps=((0.2, 0.5), (0.8, -0.3)))
    fig = figure(res)
    ax = _axes(fig, "j0", "position")
    bands = [c for c in ax.collections if c.get_gid() == "settling band"]
    assert len(bands) == 2
    for band, (t0, t1, ref, size) in zip(bands, [(0.2, 0.8, 0.5, 0.5), (0.8, 1.2, -0.3, 0.8)]):
        xy = np.concatenate([p.vertices for p in band.get_paths()])
        assert xy[:, 0].min() == pytest.approx(t0) and xy[:, 0].max() == pytest.approx(t1,
                                                                                   abs=1e-3)
        assert xy[:, 1].min() == pytest.approx(ref - 0.05 * size)
        assert xy[:, 1].max() == pytest.approx(ref + 0.05 * size)
    for what in ("position", "error", "effort"):
        marks = [ln.get_xdata()[0] for ln in _axes(fig, "j1", what).lines
                 if ln.get_gid() == "step"]
        assert marks == pytest.approx([0.2, 0.8])
    settled = [ln.get_xdata()[0] for ln in _axes(fig, "j0", "error").lines
               if ln.get_gid() == "settled"]
    assert settled == pytest.approx([0.2 + 0.3, 0.8 + 0.3], abs=2e-3)


def test_labels_carry_the_real_threshold() -> None:
    res = synthetic_result(1, threshold=0.05)
    fig = figure(res)
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "5 %" in legend and "2 %" not in legend
    assert _axes(fig, "j0", "position").get_title() == "j0: T_s 0.3 s, |u| ≤ 5 N m"
    text = "\n".join(summary_lines(res))
    assert "settled to 5 % in 0.300 s" in text and "2 %" not in text


def test_unsettled_steps_say_so_in_words() -> None:
    """Not 'settled to 2 % in not settled': the error left, where the window ended."""
    res = synthetic_result(1, horizon=0.4)  # T_s 0.3 s, step at 0.2 s: the run ends first
    text = "\n".join(summary_lines(res))
    assert "not settled" not in text
    e_end = float(abs(res.q[-1, 0] - res.q_ref[-1, 0]))
    assert (f"step at 0.2 s: did not settle to 2 % within the run (error {e_end:.3g} rad at "
            f"the end, {100 * e_end / 0.5:.3g} % of the step)") in text
    fig = figure(res)  # the error axis, zoomed on the band, still shows the error left
    assert _axes(fig, "j0", "error").get_ylim()[1] >= e_end
    res = synthetic_result(1, horizon=1.0, steps=((0.2, 0.5), (0.4, 0.0)))
    text = "\n".join(summary_lines(res))
    assert "step at 0.2 s: did not settle to 2 % before the next step at 0.4 s (error" in text
    assert "step at 0.4 s: settled to 2 % in 0.300 s" in text
    res = synthetic_result(1, horizon=1.0, disturbances=(Disturbance(0, 0.35, 0.4, 1.0),))
    assert "before the disturbance at 0.35 s" in "\n".join(summary_lines(res))


#: The keys of the JSON summary; changing them means raising SUMMARY_FORMAT.
