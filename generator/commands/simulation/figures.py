"""The figures of a run: q, error and effort per joint (several laws compared in one
figure), and the adaptive law's estimates; made without pyplot.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...core.errors import CtcgenError
from ...core.files import atomic_write
from .results import AdaptiveResult, SimulationResult
from .summary import ESTIMATE_FLOOR, estimate_changes, estimate_errors, percent

#: The figure's grid: joints side by side in at most this many columns.
PLOT_COLUMNS = 4
#: Size of one joint's panel (position, error, effort) [inch] and the resolution:
#: four columns stay within 4 * 4.6 * 110 = 2024 px.
PLOT_PANEL = (4.6, 4.8)
PLOT_DPI = 110
#: After steps, the error axis shows this many times the settling band (at least).
PLOT_ERROR_ZOOM = 5.0


def figure_class() -> Any:
    """matplotlib's Figure, used without pyplot: no global backend or figure registry
    is touched, nothing needs closing, and savefig renders with Agg."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise CtcgenError("plotting needs matplotlib: pip install 'ctcgen[plot]'") from None
    return Figure


def _note(ax: Any, text: str, color: str) -> None:
    """A small note in an axes' lower left corner (before the first step: mostly free)."""
    ax.text(0.01, 0.04, text, transform=ax.transAxes, ha="left", va="bottom", fontsize=8,
            color=color, zorder=5, bbox={"boxstyle": "round,pad=0.2", "fc": "white",
                                         "ec": "none", "alpha": 0.85})


def _effort_unit(unit: str) -> str:
    return "N m" if unit == "rad" else "N"


#: The colour of each law's curves when laws are compared in one figure.
LAW_COLOURS = ("C0", "C3", "C2", "C4", "C1", "C5")


def figure(result: SimulationResult | Sequence[SimulationResult], title: str = "") -> Any:
    """The figure of a run, as a matplotlib Figure (not saved, not shown; made without
    pyplot, so it needs no closing; in a notebook it displays as it is). Given several
    runs of one scenario (:func:`simulate_laws`), their laws are compared: each law's
    q, error and effort in its own colour (:data:`LAW_COLOURS`) in the same panels.

    One panel per joint, in a grid of at most :data:`PLOT_COLUMNS` columns; each panel
    stacks q with q_ref, the error q - q_ref and the effort u with its limits. After a
    step the settling band (+-threshold x the step, around the reference) is shaded,
    the step time and the measured settling time are marked; a disturbance is shaded on
    the joint it acts on. The axes carry labels ``JOINT:position``, ``JOINT:error`` and
    ``JOINT:effort`` (``Axes.get_label()``); the shaded spans have the gids
    ``disturbance`` and ``settling band``, the vertical lines ``step`` and ``settled``.
    """
    results = [result] if isinstance(result, SimulationResult) else list(result)
    result = results[0]
    if any(len(r.summary) != len(r.joint_names) for r in results):
        raise ValueError("figure() needs a summarized result, as ctcgen.simulate returns")
    compared = len(results) > 1
    Figure = figure_class()
    sc = result.scenario
    handles = _legend_handles(result, results if compared else None)
    nq = len(result.joint_names)
    rows = -(-nq // PLOT_COLUMNS)
    cols = -(-nq // rows)  # balanced: 5 joints in 3 + 2, not 4 + 1
    legend_cols = min(len(handles), 5 if cols > 1 else 3)
    # long labels (runs named by law and plant) take more room: fewer columns
    longest = max(len(h.get_label()) for h in handles)
    legend_cols = max(1, min(legend_cols, int(12 * max(PLOT_PANEL[0] * cols, 6.4) // longest)))
    # Fixed margins in inches (title, y labels, x labels and legend), so that text keeps
    # its size and place whatever the number of panels.
    w, h = PLOT_PANEL
    width = max(w * cols, 6.4)
    top, bottom = 0.55, 0.7 + 0.2 * -(-len(handles) // legend_cols)
    height = h * rows + top + bottom
    fig = Figure(figsize=(width, height), dpi=PLOT_DPI)
    outer = fig.add_gridspec(rows, cols, left=0.95 / width, right=1 - 0.15 / width,
                             top=1 - top / height, bottom=bottom / height, wspace=0.36,
                             hspace=0.2)
    t = result.t
    first = None
    for i, (name, s) in enumerate(zip(result.joint_names, result.summary)):
        inner = outer[i // cols, i % cols].subgridspec(3, 1, hspace=0.1,
                                                        height_ratios=(1.2, 1, 1))
        ax_q = fig.add_subplot(inner[0], sharex=first)
        first = first or ax_q
        ax_e = fig.add_subplot(inner[1], sharex=first)
        ax_u = fig.add_subplot(inner[2], sharex=first)
        for ax, what in ((ax_q, "position"), (ax_e, "error"), (ax_u, "effort")):
            ax.set_label(f"{name}:{what}")
            ax.grid(True, color="0.92", lw=0.6)
        for ax in (ax_q, ax_e):
            ax.tick_params(labelbottom=False)
        limit = "" if s.effort_limit is None else \
            f", |u| ≤ {s.effort_limit:g} {_effort_unit(s.unit)}"
        ax_q.set_title(f"{name}: T_s {s.requested_t_s:g} s{limit}", fontsize=10)
        ax_q.set_ylabel(f"q [{s.unit}]")
        ax_e.set_ylabel(f"error [{s.unit}]")
        ax_u.set_ylabel(f"u [{_effort_unit(s.unit)}]")
        if i + cols >= nq:
            ax_u.set_xlabel("time [s]")
        fig.align_ylabels([ax_q, ax_e, ax_u])

        for st in s.steps:
            band = s.threshold * st.size
            span = [st.t_step, st.t_end]  # q_ref holds st.after over the window
            ax_q.fill_between(span, st.after - band, st.after + band, color="0.55", alpha=0.3,
                              lw=0, gid="settling band")
            ax_e.fill_between(span, -band, band, color="0.55", alpha=0.3, lw=0,
                              gid="settling band")
            for ax in (ax_q, ax_e, ax_u):
                ax.axvline(st.t_step, color="0.45", ls="--", lw=0.8, gid="step")
            if st.settling_time is not None and not compared:
                t_set = st.t_step + st.settling_time
                ax_e.axvline(t_set, color="C3", ls=":", lw=1.0, gid="settled")
                ax_e.annotate(f"{st.settling_time:.3f} s", (t_set, 1.0),
                              xycoords=("data", "axes fraction"), xytext=(2, -2),
                              textcoords="offset points", ha="left", va="top", fontsize=8,
                              color="C3")
        for d in sc.disturbances:
            if d.joint == i:
                for ax in (ax_q, ax_e, ax_u):
                    ax.axvspan(d.start, d.end, color="C4", alpha=0.2, lw=0, gid="disturbance")

        ax_q.plot(t, result.q_ref[:, i], "--", color="0.35", lw=1.2)
        ax_e.axhline(0.0, color="0.6", lw=0.8)
        for k, r in enumerate(results):
            colour = LAW_COLOURS[k % len(LAW_COLOURS)] if compared else None
            ax_q.plot(r.t, r.q[:, i], color=colour or "C0", lw=1.4, gid=f"q:{r.name}")
            ax_e.plot(r.t, r.q[:, i] - r.q_ref[:, i], color=colour or "C3", lw=1.2,
                      gid=f"error:{r.name}")
            ax_u.plot(r.t, r.u[:, i], color=colour or "C2", lw=1.2, gid=f"effort:{r.name}")
        e = np.concatenate([r.q[:, i] - r.q_ref[:, i] for r in results])
        if s.steps:
            # Zoomed on the band, where settling is decided; the position shows the rest.
            # A step that did not settle widens the view to its last error.
            band = max(s.threshold * st.size for st in s.steps)
            zoom = max(PLOT_ERROR_ZOOM * band, 1.5 * max(st.error_at_end for st in s.steps))
            if np.max(np.abs(e)) > zoom:
                ax_e.set_ylim(-zoom, zoom)
                _note(ax_e, f"zoomed: ±{zoom / band:.3g} × the band", "0.3")
        if s.effort_limit is not None:
            lo, hi = ax_u.get_ylim()
            for sign in (1, -1):
                ax_u.axhline(sign * s.effort_limit, color="C1", ls=":", lw=1.2, gid="limit")
            if max(r.summary[i].peak_effort for r in results) < 0.5 * s.effort_limit:
                # A far-away limit would flatten the curve: keep the data's scale (the
                # panel's title gives the limit).
                ax_u.set_ylim(lo, hi)
    if first is not None:
        first.set_xlim(t[0], t[-1])

    default = "computed-torque control: tracking, error and effort" if not compared else \
        "compared: " + ", ".join(r.name for r in results)
    fig.suptitle(title or default, fontsize=12,
                 y=1 - 0.12 / height, va="top")
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0),
               ncols=legend_cols, fontsize=9, frameon=False)
    return fig


def _legend_handles(result: SimulationResult,
                    compared: Sequence[SimulationResult] | None = None) -> list[Any]:
    """One legend for the whole figure: what each line style and shade means (with
    several laws, one colour per law)."""
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    threshold = result.summary[0].threshold if result.summary else 0.0
    handles: list[Artist] = [Line2D([], [], ls="--", color="0.35", label="q_ref (reference)")]
    if compared:
        handles += [Line2D([], [], color=LAW_COLOURS[k % len(LAW_COLOURS)],
                           label=f"{r.name}: q, error, u") for k, r in enumerate(compared)]
    else:
        handles += [Line2D([], [], color="C0", label="q (simulated)"),
                    Line2D([], [], color="C3", label="error q - q_ref"),
                    Line2D([], [], color="C2", label="u (applied effort)")]
    if any(s.effort_limit is not None for s in result.summary):
        handles.append(Line2D([], [], ls=":", color="C1", label="effort limit"))
    if any(s.steps for s in result.summary):
        handles += [Line2D([], [], ls="--", lw=0.8, color="0.45", label="step"),
                    Patch(color="0.55", alpha=0.3, lw=0,
                          label=f"settling band: ±{percent(threshold)} of the step"),
                    *([] if compared else [Line2D([], [], ls=":", color="C3",
                                                  label=f"settled to {percent(threshold)} "
                                                        "(measured)")])]
    if result.scenario.disturbances:
        handles.append(Patch(color="C4", alpha=0.2, lw=0, label="disturbance"))
    return handles


def plot(result: SimulationResult | Sequence[SimulationResult], path: str | os.PathLike[str],
         title: str = "") -> None:
    """Write :func:`figure` to ``path``; the format follows the suffix (png, pdf, svg...)."""
    fig = figure(result, title)
    atomic_write(path, lambda fh: fig.savefig(fh, format=Path(path).suffix[1:] or "png"),
                 binary=True)


def estimates_figure(result: AdaptiveResult, title: str = "") -> Any:
    """The estimates of an adaptive run as a matplotlib Figure, each on its own scale
    (:func:`estimate_scale`): how far each moved, :func:`estimate_changes`, and, when the
    plant is known, each relative error :func:`estimate_errors` on a log scale. Axes
    labels ``estimates`` and ``estimate errors``.

    Up to :data:`ESTIMATE_LEGEND` base parameters: a line each, labelled with its name.
    Beyond, each panel shows the spread over all of them (gids ``range``: min to max,
    ``band``: the 10th to the 90th percentile, and the ``median`` line) and the
    :data:`ESTIMATE_NAMED` parameters largest at the end as lines labelled with their
    names (the largest change, or the largest error)."""
    if result.pi_hat is None:
        raise ValueError("estimates_figure() needs the result of simulate_adaptive")
    Figure = figure_class()
    rows = 1 if result.pi_plant is None else 2
    fig = Figure(figsize=(8.0, 2.6 * rows + 1.0), dpi=PLOT_DPI)
    axes = [fig.add_subplot(rows, 1, r + 1) for r in range(rows)]
    t = result.t
    nb = result.pi_hat.shape[1]
    names = result.base_names or tuple(f"b{k}" for k in range(nb))
    many = nb > ESTIMATE_LEGEND

    def panel(ax: Any, values: np.ndarray, log: bool) -> None:
        if log:
            ax.set_yscale("log")
            values = np.maximum(values, ESTIMATE_PLOT_FLOOR)
        if not many:
            for k, name in enumerate(names):
                ax.plot(t, values[:, k], lw=1.0, label=name)
            return
        lo, p10, med, p90, hi = np.percentile(values, [0, 10, 50, 90, 100], axis=1)
        ax.fill_between(t, lo, hi, color="C0", alpha=0.12, lw=0, gid="range",
                        label=f"all {nb}: min to max")
        ax.fill_between(t, p10, p90, color="C0", alpha=0.3, lw=0, gid="band",
                        label="10th to 90th percentile")
        ax.plot(t, med, color="C0", lw=1.4, label="median", gid="median")
        worst = np.argsort(-np.abs(values[-1]), kind="stable")[:ESTIMATE_NAMED]
        for c, k in enumerate(worst):
            ax.plot(t, values[:, k], lw=1.0, color=f"C{c + 1}", label=names[k])
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)

    if many:  # the legends beside the panels, not over the curves
        fig.set_size_inches(10.0, fig.get_size_inches()[1])
        fig.subplots_adjust(right=0.75)
    ax = axes[0]
    ax.set_label("estimates")
    panel(ax, estimate_changes(result), log=False)
    ax.set_ylabel("(pi_hat - pi_hat(0)) / scale", fontsize=9)
    ax.grid(True, color="0.92", lw=0.6)
    if rows == 2:
        ax_e = axes[1]
        ax_e.set_label("estimate errors")
        panel(ax_e, estimate_errors(result), log=True)
        ax_e.set_ylabel("|pi_hat - pi_plant| / scale", fontsize=9)
        ax_e.grid(True, color="0.92", lw=0.6)
    axes[-1].set_xlabel("time [s]")
    for a in axes:
        a.set_xlim(t[0], t[-1])
    if not many:
        axes[0].legend(fontsize=7, ncols=min(4, nb), loc="best", frameon=False)
    what = "largest at the end named" if many else "each"
    fig.suptitle(title or f"adaptive law: estimates of the {nb} base parameters",
                 fontsize=11)
    fig.text(0.5, 0.925, f"scale: max(|pi_b|, the value whose effect on the efforts is "
             f"{ESTIMATE_FLOOR:g} x the largest parameter's); {what}", ha="center",
             fontsize=7, color="0.35")
    return fig


#: :func:`estimates_figure` names the parameters in a legend up to this many; beyond, it
#: draws their spread and names the ESTIMATE_NAMED largest at the end.
ESTIMATE_LEGEND = 16
ESTIMATE_NAMED = 5
#: The error panel's log scale starts here (an error crossing zero would dive to 1e-16).
ESTIMATE_PLOT_FLOOR = 1e-6


def plot_estimates(result: AdaptiveResult, path: str | os.PathLike[str], title: str = "") -> None:
    """Write :func:`estimates_figure` to ``path`` (format from the suffix)."""
    fig = estimates_figure(result, title)
    atomic_write(path, lambda fh: fig.savefig(fh, format=Path(path).suffix[1:] or "png"),
                 binary=True)


def estimates_path(path: str | os.PathLike[str]) -> Path:
    """Where ``ctcgen simulate --plot PATH`` writes an adaptive run's estimates:
    PATH's stem + ``_estimates``, same suffix."""
    p = Path(path)
    return p.with_name(f"{p.stem}_estimates{p.suffix}")
