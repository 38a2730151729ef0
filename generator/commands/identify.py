"""Identification: measurement logs -> the dynamic parameters pi -> a description.

:func:`identify` fits the base parameters pi_b of u = Y_b(q, qd, qdd) pi_b
(:mod:`ctcgen.model.parameters`) to the logs (:mod:`ctcgen.commands.logs`), in two or three steps:

1. Ordinary least squares on the stacked base regressor, then again with each joint's
   rows weighted by 1 / sigma_j, sigma_j^2 its residual variance (weighted least
   squares). The covariance of pi_b is s^2 ((W Y_b)^T (W Y_b))^-1, s^2 the weighted
   residual variance, for samples with independent noise; a low-passed log's residuals
   are correlated over rate / (2 cutoff) samples, which the covariance takes into
   account (see :func:`_weighted_least_squares`). The relative standard deviation of
   each base parameter is 100 std / |pi_b| %.
2. Unless ``consistent=False``: a physically consistent fit of the full pi (a convex
   problem solved by Clarabel through cvxpy, SCS when Clarabel is missing)::

       minimise  || W (Y_b B pi - u) ||^2 + lambda || D (pi - pi_0) ||^2
       subject to  J_i(pi) >= margin (positive definite, per body),  m_i >= 0,
                   viscous, Coulomb, armature >= 0

   with J_i = [[tr(I_i)/2 1 - I_i, h_i], [h_i^T, m_i]] the pseudo-inertia of body i
   (Wensing, Kim and Slotine 2017; I_i about the body frame's origin, h_i = m_i c_i),
   B the base map (pi_b = B pi), pi_0 the description's pi and D the scaling of
   :func:`parameter_scales` (each parameter divided by a typical size of its kind, so
   that D (pi - pi_0) is dimensionless). With the rows weighted by 1 / sigma_j, the
   data term is the sum of squared standardised residuals (a log-likelihood), so
   lambda (REGULARISATION, 1) is the precision of a prior on the relative deviations
   from the description: the prior is worth one sample's residual, which N nq
   equations outweigh in every direction the data excite; the description fills in
   only what they leave free. The data term is reduced by a QR decomposition of W Y_b
   (NB rows instead of N nq), so the problem's size does not grow with the log; the
   solver minimises the norm of the stacked residual, which has the same minimiser.
3. With ``consistent=False``, pi is the description's pi moved by the smallest scaled
   change that gives the least-squares pi_b:
   pi = pi_0 + D^-1 (B D^-1)^+ (pi_b - B pi_0); where it is not physical it is
   projected onto the physical set (:func:`project_physical`) with a warning.

The regressor is never held whole, nor are the log's estimates: :func:`_accumulate`
evaluates and filters it in chunks (:func:`_chunked`, each chunk's q, qd, qdd from
:meth:`~ctcgen.commands.logs.Samples.rows`) and folds each joint's rows into the R factor
of [Y_j, u_j]; every fit and residual comes from those factors, and the memory that grows
with a log is the log as read. Warnings (units, glitches, the cut-off, a
projection, base parameters the logs do not determine) are issued as
:class:`IdentificationWarning` and kept in ``Identification.notes``.

The identified pi is written into a copy of the description (:func:`with_parameters`):
each body's change is put on its moving link (the joint's child, in its frame), and
the links merged into it by fixed joints keep their values, unless the moving link
would then not be physical: it then takes the whole body and they become massless.
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..core.blas import single_threaded_blas
from ..core.errors import CtcgenError, IdentificationError, LogError
from ..core.progress import Progress
from ..description.overlay import LoggedEffort
from ..description.robot import WORLD, Joint, Link, RobotDescription
from ..model.parameters import BaseParameters, Layout
from .bags import DEFAULT_TOPIC, EffortConvention, read_logs
from .logs import STILL_NOISE, Log, Samples, check_log, estimate, still_joints
from .regressor import COMPILE_SAMPLES, SparseRegressor, sparse_regressor

#: The weight lambda of the regularisation of the consistent fit (see the module doc).
REGULARISATION = 1.0
#: Each body's scaled pseudo-inertia must exceed this (positive definite, not only
#: semi-definite: the written link's inertia about its COM must be valid).
MARGIN = 1e-9
#: A base regressor whose column-scaled condition number exceeds this does not
#: determine the base parameters: the logs do not excite the robot enough.
MAX_CONDITION = 1e10
#: Joint residual standard deviations are at least this fraction of the largest joint
#: effort RMS (noise-free logs would otherwise get infinite weights).
SIGMA_FLOOR = 1e-7


@dataclass(frozen=True, eq=False)
class HeldOut:
    """The prediction on one held-out log (``identify(..., validate=...)``): per joint the
    RMS of the measured effort (low-passed as the fitted logs are) and of its difference
    from the effort that the description and the identified model predict (Y_b at the
    log's filtered q, qd, qdd times their pi_b), over the equations the fit would use."""

    path: str
    samples: int
    rms_u: np.ndarray  # (nq,)
    rms_description: np.ndarray  # (nq,)
    rms: np.ndarray  # (nq,) the identified model's
    lines: tuple[int, int] = (0, 0)  # the file lines of its first and last sample

    @property
    def relative_description(self) -> np.ndarray:
        """rms_description / rms_u per joint (inf where u is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.rms_u > 0, self.rms_description / self.rms_u, np.inf)

    @property
    def relative(self) -> np.ndarray:
        """rms / rms_u per joint (inf where u is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.rms_u > 0, self.rms / self.rms_u, np.inf)

    @property
    def ratio(self) -> np.ndarray:
        """rms_description / rms per joint: how many times the identified model predicts
        better (inf where its error is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.rms > 0, self.rms_description / self.rms, np.inf)


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify`. Arrays: pi (np,), pi_b and std (nb,), per-joint
    values (nq,); ``u``, ``u_fit``, ``u_description`` (n, nq) the efforts used, as fitted
    and as the description predicts them, ``t`` (n,) and ``segments`` (a (start, stop)
    row range per log) for the plot: every kept sample, or every k-th of them when the
    logs have more than PLOT_SAMPLES (n at most PLOT_SAMPLES plus one per log).

    ``description`` is the identified description (None when the least-squares pi is
    not physical: ``problems`` says why, and :meth:`write_yaml` refuses).
    """

    original: RobotDescription
    description: RobotDescription | None
    base: BaseParameters
    consistent: bool
    pi: np.ndarray
    pi_b: np.ndarray
    pi_b_ls: np.ndarray
    pi_description: np.ndarray
    std: np.ndarray
    sigma: np.ndarray
    rms_description: np.ndarray
    rms_ls: np.ndarray
    rms: np.ndarray
    cond: float
    cond_unscaled: float
    samples: int
    logs: tuple[str, ...]
    filters: tuple[str, ...]
    ignored: tuple[tuple[str, ...], ...]
    t: np.ndarray
    segments: tuple[tuple[int, int], ...]
    u: np.ndarray
    u_fit: np.ndarray
    u_description: np.ndarray
    regularisation: float
    solver: str
    problems: tuple[str, ...]
    roundtrip_error: float
    moved_whole: tuple[str, ...]
    seconds: float
    reading: tuple[str, ...] = ()  # how bags were read and efforts converted (the report's)
    #: warnings, one line each (units, glitches, the cut-off, a projection, parameters
    #: the logs hardly determine); :func:`identify` also issues each as an
    #: :class:`IdentificationWarning`, and the report lists them
    notes: tuple[str, ...] = ()
    #: (nb,) bool: the base parameters that the logs determine (std within DETERMINED of
    #: their typical size); None: not assessed
    determined: np.ndarray | None = None
    #: the prediction on each held-out log (``validate``); () when none was given
    validation: tuple[HeldOut, ...] = ()

    @property
    def relative_std(self) -> np.ndarray:
        """100 std / |pi_b| [%] per base parameter (inf where pi_b is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.pi_b_ls != 0, 100.0 * self.std / np.abs(self.pi_b_ls), np.inf)

    def header(self) -> str:
        """The header comment of the written YAML (no timestamps, no absolute paths)."""
        logs = ", ".join(Path(p).name for p in self.logs)
        fit = (f"physically consistent fit (pseudo-inertias positive definite; cvxpy + "
               f"{self.solver.split(',')[0]}, lambda {self.regularisation:g})"
               if self.consistent else
               "weighted least squares, smallest scaled change of the description")
        return (f"{IDENTIFIED_MARKER} {__version__} from {Path(self.original.source).name} "
                f"and {logs} ({self.samples} samples):\n{fit}.\nOnly the links' mass, com, "
                f"inertia and the joints' friction and armature differ from the "
                f"description.")

    def yaml_text(self) -> str:
        """The identified description as YAML (:func:`ctcgen.description.yaml_format.to_yaml`)."""
        from ..description.yaml_format import to_yaml

        if self.description is None:
            fit = "consistent" if self.consistent else "least-squares"
            hint = ("give a larger --regularisation, or logs that excite the robot more"
                    if self.consistent else
                    "identify with the consistent fit (--consistent, the default)")
            raise IdentificationError(
                f"the {fit} parameters are not physical (" + "; ".join(self.problems)
                + f"): no description written; {hint}")
        return to_yaml(self.description, self.header())

    def write_yaml(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`yaml_text` to ``path`` (atomically)."""
        from ..core.files import atomic_write

        text = self.yaml_text()
        atomic_write(path, lambda fh: fh.write(text))

    def report(self, digits: int = 6) -> str:
        """The report, as markdown: the data, per joint the residual RMS, per base
        parameter its values and relative standard deviation, the condition number."""
        joints = self.original.joint_names
        units = [j.effort_unit for j in self.original.actuated]
        out = [f"# Identification of {self.original.name}", "",
               f"- description: `{Path(self.original.source).name}`",
               f"- logs: {', '.join(f'`{Path(p).name}`' for p in self.logs)}",
               *(f"- {n}" if not n.startswith("  ") else n for n in self.reading),
               f"- samples used: {self.samples} ({self.samples * len(joints)} equations, "
               f"{self.base.nb} base parameters)"]
        for p, f, ign in zip(self.logs, self.filters, self.ignored):
            out.append(f"- `{Path(p).name}`: filter: {f}")
            if ign:
                out.append(f"  - columns not used: {', '.join(ign)}")
        out += [f"- condition number of the stacked base regressor (rows weighted by "
                f"1/sigma_j, columns scaled to unit norm): {self.cond:.4g} (unscaled: "
                f"{self.cond_unscaled:.4g})",
                "- fit: " + (f"physically consistent (cvxpy + {self.solver}; regularisation "
                             f"lambda = {self.regularisation:g})" if self.consistent else
                             "weighted least squares only (--no-consistent)"),
                f"- identify took {self.seconds:.2f} s", ""]
        if self.notes:
            out += ["## Warnings", ""] + [f"- {n}" for n in self.notes] + [""]
        if self.problems:
            out += ["**Not physical:** " + "; ".join(self.problems), ""]
        if self.moved_whole:
            out += ["Bodies written whole onto their moving link (the links fixed to it "
                    "made massless): " + ", ".join(self.moved_whole), ""]
        out += ["## Residual RMS per joint", "",
                "| joint | unit | description | least squares | identified | sigma_j |",
                "|---|---|---|---|---|---|"]
        for k, j in enumerate(joints):
            out.append(f"| {j} | {units[k]} | {self.rms_description[k]:.{digits}g} | "
                       f"{self.rms_ls[k]:.{digits}g} | {self.rms[k]:.{digits}g} | "
                       f"{self.sigma[k]:.{digits}g} |")
        if self.consistent:
            ls = float(np.sqrt(np.mean(self.rms_ls ** 2)))
            cons = float(np.sqrt(np.mean(self.rms ** 2)))
            diff = np.abs(self.pi_b - self.pi_b_ls)
            with np.errstate(divide="ignore", invalid="ignore"):
                in_std = np.where(self.std > 0, diff / self.std, np.inf)
            worst = int(np.argmax(in_std))
            out += ["", f"The consistent fit raises the residual RMS (all joints) from "
                        f"{ls:.{digits}g} to {cons:.{digits}g} ({_ratio(cons, ls)}); its base "
                        f"parameters differ from the least-squares ones by at most "
                        f"{float(in_std[worst]):.3g} standard deviations "
                        f"(b{worst}).", ""]
        out += ["", "## Base parameters", "",
                "| | name | description | least squares | identified | std | rel. std % "
                "| determined | combination |", "|---|---|---|---|---|---|---|---|---|"]
        lines = self.base.lines(digits)
        desc_b = self.base.to_base(self.pi_description)
        rel = self.relative_std
        for b, name in enumerate(self.base.base_names):
            combination = lines[b].split(" = ", 1)[1]
            out.append(f"| b{b} | {name} | {desc_b[b]:.{digits}g} | {self.pi_b_ls[b]:.{digits}g}"
                       f" | {self.pi_b[b]:.{digits}g} | {self.std[b]:.3g} | "
                       f"{rel[b]:.3g} | {self._determined_text(b)} | {combination} |")
        if self.base.unidentifiable:
            out += ["", "No effect on u (kept from the description where the fit allows): "
                    + ", ".join(self.base.unidentifiable)]
        out += ["", "## Held-out prediction", "", *self._held_out_lines(digits, units)]
        return "\n".join(out) + "\n"

    def _held_out_lines(self, digits: int, units: Sequence[str]) -> list[str]:
        if not self.validation:
            return ["No held-out log was given (--validate LOG): the residuals above are "
                    "of the fitted logs only."]
        out = ["The effort that each model predicts on logs the fit did not see (Y_b at "
               "the log's filtered q, qd, qdd times the model's pi_b) against the measured "
               "(low-passed) effort: RMS of the difference over the equations a fit would "
               "use, and that RMS relative to the effort's.", "",
               "| log | joint | unit | samples | u RMS | description | identified | "
               "description % | identified % | description / identified |",
               "|---|---|---|---|---|---|---|---|---|---|"]
        for v in self.validation:
            for k, j in enumerate(self.original.joint_names):
                out.append(f"| `{Path(v.path).name}`:{v.lines[0]}-{v.lines[1]} | {j} | "
                           f"{units[k]} | {v.samples} | {v.rms_u[k]:.{digits}g} | "
                           f"{v.rms_description[k]:.{digits}g} | {v.rms[k]:.{digits}g} | "
                           f"{100 * v.relative_description[k]:.3g} | "
                           f"{100 * v.relative[k]:.3g} | {v.ratio[k]:.3g} |")
        return out

    def _determined_text(self, b: int) -> str:
        if self.determined is None:
            return ""
        if self.determined[b]:
            return "yes"
        return "**no**: the description's" if self.consistent else "**no**: noise"

    def write_report(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`report` to ``path`` (atomically)."""
        from ..core.files import atomic_write

        text = self.report()
        atomic_write(path, lambda fh: fh.write(text))

    def figure(self) -> Any:
        """Measured vs predicted effort per joint (identified and description), one
        panel per joint, as a matplotlib Figure made without pyplot."""
        try:
            from matplotlib.figure import Figure  # without pyplot: no global state
        except ImportError:
            raise CtcgenError("plotting needs matplotlib: pip install 'ctcgen[plot]'") from None
        joints = self.original.joint_names
        nq = len(joints)
        fig = Figure(figsize=(9.0, 2.2 * nq + 0.9), dpi=110)
        axes = fig.subplots(nq, 1, sharex=True, squeeze=False)[:, 0]
        x = np.arange(len(self.t), dtype=float)
        many = len(self.segments) > 1
        filtered = any(not f.startswith("none") for f in self.filters)
        measured = "measured (low-passed)" if filtered else "measured"
        for k, (ax, name) in enumerate(zip(axes, joints)):
            unit = self.original.actuated[k].effort_unit
            for start, stop in self.segments:
                xs = x[start:stop] if many else self.t[start:stop]
                first = start == self.segments[0][0]
                ax.plot(xs, self.u[start:stop, k], color="0.75", lw=3.0,
                        label=measured if first else None)
                ax.plot(xs, self.u_description[start:stop, k], color="C1", lw=0.9, ls="--",
                        label="description" if first else None)
                ax.plot(xs, self.u_fit[start:stop, k], color="C0", lw=1.0,
                        label="identified" if first else None)
            ax.set_label(f"{name}:effort")
            ax.set_ylabel(f"u [{unit}]")
            ax.set_title(f"{name}: residual RMS {self.rms_description[k]:.3g} -> "
                         f"{self.rms[k]:.3g} {unit}", fontsize=10)
            ax.grid(True, color="0.92", lw=0.6)
        axes[-1].set_xlabel("sample (logs one after the other)" if many else "time [s]")
        axes[0].legend(loc="upper right", fontsize=8, ncols=3)
        fig.suptitle(f"{self.original.name}: measured and predicted effort", fontsize=12)
        fig.tight_layout()
        return fig

    def plot(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`figure` to ``path``; the format follows the suffix."""
        from ..core.files import atomic_write

        fig = self.figure()
        atomic_write(path, lambda fh: fig.savefig(fh, format=Path(path).suffix[1:] or "png"),
                     binary=True)


class IdentificationWarning(UserWarning):
    """A log's likely problem (units, a glitch, the cut-off) or a result's caveat (a
    projection onto physical parameters, base parameters the logs hardly determine)."""


#: The header comment of an identified description (the CLI overwrites only such files
#: without --force).
IDENTIFIED_MARKER = "Identified by ctcgen"


def _ratio(a: float, b: float) -> str:
    return f"x {a / b:.4g}" if b > 0 else "from 0"


def identify(robot: RobotDescription | str | os.PathLike[str],
             logs: Sequence[Log | str | os.PathLike[str]], *, consistent: bool = True,
             cutoff: float | None = None, regularisation: float = REGULARISATION,
             progress: Progress | None = None, topic: str = DEFAULT_TOPIC,
             time_source: str = "header", max_gap: float | None = None, effort_scale: float = 1.0,
             logged_effort: Mapping[str, LoggedEffort] | None = None,
             validate: Sequence[Log | str | os.PathLike[str]] = (),
             holdout: float = 0.0) -> Identification:
    """Identify the dynamic parameters of ``robot`` from measurement logs.

    Parameters
    ----------
    robot : RobotDescription or path-like
        The description (its geometry is kept; its pi is the prior of the fit).
    logs : sequence of Log or path-like
        The logs (:func:`ctcgen.commands.logs.read_log`), or ROS bags
        (:func:`ctcgen.commands.bags.read_bag`: a rosbag2 folder, .mcap, .db3, or a
        ROS 1 .bag); at least one.
    consistent : bool
        Add the physically consistent fit (default); else least squares only.
    cutoff : float, optional
        Low-pass cut-off [Hz] for logs without qd and qdd (default: per log,
        :func:`ctcgen.commands.logs.default_cutoff`: 5 times the band of q, at most 20 % of the
        sample rate).
    regularisation : float
        lambda of the consistent fit (> 0).
    progress : Progress, optional
        Stage timings on stderr.
    topic, time_source, max_gap : optional
        For bags: the JointState topic, the time source ("header" stamps or "receive"
        times) and the longest interval [s] interpolated across
        (:func:`ctcgen.commands.bags.read_bag`).
    effort_scale, logged_effort : optional
        The logged effort -> the joint effort: u = effort_scale * sign * gear_ratio *
        scale * logged, the last three per joint from ``logged_effort`` (an overlay's,
        :func:`ctcgen.description.overlay.logged_effort`); for every log.
    validate : sequence of Log or path-like, optional
        Held-out logs (read, converted and filtered as ``logs`` are, but not fitted): the
        description's and the identified model's prediction error on each
        (:attr:`Identification.validation`, the report's "Held-out prediction").
    holdout : float, optional
        Hold out the last ``holdout`` fraction (0 <= holdout < 1) of the rows of each of
        ``logs`` (contiguous, not random rows): fit the rest, validate on these (filtered
        at the fitted part's cut-off); after ``validate``'s logs.

    Returns
    -------
    Identification

    Raises
    ------
    LogError
        A log cannot be read or filtered, or all of them hold too few samples.
    IdentificationError
        The logs do not excite every base parameter (condition number above
        MAX_CONDITION), or the solver fails.
    """
    from ..description.loader import load_description
    from ..model.recursive import RecursiveFormulation

    start = time.perf_counter()
    progress = progress or Progress(quiet=True)
    desc = robot if isinstance(robot, RobotDescription) else load_description(robot)
    if not logs:
        raise IdentificationError("identify: no logs given; give at least one (--data LOG.csv)")
    if not regularisation > 0:
        raise IdentificationError(f"identify: regularisation must be > 0, got {regularisation}")
    if not 0.0 <= holdout < 1.0:
        raise IdentificationError(f"identify: holdout {holdout:g}: expected a fraction of "
                                  "the rows, 0 <= holdout < 1, e.g. 0.2")
    notes: list[str] = []
    count = len(logs) + len(validate)
    with progress.stage("read", f"{count} log{'s' if count > 1 else ''}"):
        def read_all(paths: Sequence[Log | str | os.PathLike[str]]
                     ) -> tuple[list[Log], list[str]]:
            read, reading = read_logs(paths, desc, topic=topic, time=time_source,
                                      max_gap=max_gap, cutoff=cutoff, progress=progress,
                                      effort=EffortConvention(effort_scale,
                                                              logged_effort or {}))
            for lg in read:
                if lg.joint_names != desc.joint_names:
                    raise IdentificationError(f"{lg.path}: a log of the joints "
                                              f"{', '.join(lg.joint_names)}, not of "
                                              f"{desc.name}'s")
                notes.extend(check_log(lg, desc))
            return read, reading

        read, reading = read_all(logs)
        held, held_reading = read_all(validate)
        reading += [x for x in held_reading if x not in reading]  # the effort's note once
        tails: list[Log] = []
        if holdout > 0:
            parts = [_split(lg, holdout) for lg in read]
            read, tails = [head for head, _ in parts], [tail for _, tail in parts]
        if cutoff is not None and all(lg.qd is not None for lg in read):
            raise LogError(read[0].path, int(read[0].lines[0]), "a cut-off was given but no "
                           "log is filtered (every one has qd and qdd)",
                           "leave out --cutoff, or drop the qd_ and qdd_ columns")
        samples = [estimate(lg, cutoff) for lg in read]
        stills = [still_joints(lg) for lg in read]
        held_samples = [estimate(lg, cutoff) for lg in held]
        held_samples += [estimate(lg, smp.filter.cutoff or cutoff)
                         for lg, smp in zip(tails, samples)]
        del read, held, tails
        for smp in samples + held_samples:
            notes += smp.filter.notes
    form = RecursiveFormulation.of(desc)
    n = sum(len(smp.t[smp.keep]) for smp in samples)
    with progress.stage("regressor", "base parameters and the base regressor's nonzeros"):
        base = form.base_parameters()
        regressor = sparse_regressor(form)
        if n + sum(len(smp.t[smp.keep]) for smp in held_samples) >= COMPILE_SAMPLES:
            regressor = regressor.compiled()
    nq, nb = desc.nq, base.nb
    if n <= nb:
        last = samples[-1]
        raise LogError(last.path, int(last.lines[-1]),
                       f"{n} samples in all (after the filters' trim), but the fit needs "
                       f"more than {nb}, the number of base parameters",
                       "log a longer run (or more runs)")
    pi0 = form.parameters()
    b0 = base.to_base(pi0)
    stride = max(1, math.ceil(n / PLOT_SAMPLES))  # every stride-th kept sample plotted
    with progress.stage("accumulate", f"Y_b in chunks, {n * nq} equations, {nb} unknowns"), \
            single_threaded_blas():
        sums = [_accumulate(smp, regressor, nb, b0, progress, stride) for smp in samples]
    notes += _effort_notes(samples, sums, desc)
    with progress.stage("fit", f"weighted least squares, {n * nq} equations, {nb} unknowns"), \
            single_threaded_blas():
        ls = _weighted_least_squares([x.factor for x in sums],
                                     [smp.filter.correlation for smp in samples],
                                     np.sum([x.counts for x in sums], axis=0), base, b0)
    if not np.all(ls.live):
        dead = [f"b{k} = {base.base_names[k]}" for k in np.flatnonzero(~ls.live)]
        notes.append(f"the logs do not move {', '.join(dead)} at all (their regressor columns "
                     f"are zero in every equation fitted): not identified, "
                     + ("the consistent fit takes them from the description" if consistent
                        else "kept at the description's values"))
    kept = sum(x.kept for x in sums)
    scales = parameter_scales(desc, pi0, samples, rms=np.sqrt(
        np.sum([x.squares for x in sums], axis=0) / kept))
    solver = ""
    problems: list[str] = []
    if consistent:
        with progress.stage("consistent", "pseudo-inertias positive definite (cvxpy)"):
            pi, solver = _consistent_fit(ls, base, pi0, scales, regularisation, desc)
            pi, _ = project_physical(pi, scales)  # the solver's roundoff at the cone's boundary
    else:
        pi = pi0 + _min_change(base.matrix, scales, ls.x - base.to_base(pi0))
        physical, projected = project_physical(pi, scales)
        if projected:
            problems = with_parameters(desc, pi)[1]
            rms_ls = float(np.sqrt(np.mean(_factor_rms(ls.joint_factors, ls.counts, ls.x) ** 2)))
            rms_p = float(np.sqrt(np.mean(_factor_rms(ls.joint_factors, ls.counts,
                                                      base.to_base(physical)) ** 2)))
            notes.append("the least-squares parameters are not physical ("
                         + "; ".join(problems) + "): written projected onto the physical "
                         f"ones (bodies, with the scaled distance: {', '.join(projected)}; "
                         f"residual RMS {rms_ls:.4g} -> {rms_p:.4g}); the consistent fit "
                         "(--consistent, the default) fits within them")
            pi = physical
    pi_b = base.to_base(pi)
    identified, found, moved = with_parameters(desc, pi)
    problems = problems or found
    roundtrip = np.nan
    if identified is not None:
        identified, roundtrip = _check_roundtrip(identified, pi, desc)
    u_fit = np.concatenate([x.plot_Y @ pi_b for x in sums])
    if held_samples:
        with progress.stage("predict", "the models' efforts on the held-out samples"), \
                single_threaded_blas():
            validation = tuple(_held_out(smp, regressor, b0, pi_b, progress)
                               for smp in held_samples)
    else:
        validation = ()
    determined = _determined(ls, base, scales)
    layout = Layout(nq)
    for smp, still in zip(samples, stills):
        for k in still:
            notes.append(f"{smp.path}: q_{desc.joint_names[k]} does not move (it spans no "
                         f"more than {STILL_NOISE:g} times its noise): its friction and "
                         f"armature are not identified by this log")
    moving = set(range(nq)).difference(*[set(x) for x in stills]) if stills else set()
    for k in set(range(nq)) - moving:  # still in every log
        determined &= ~np.any(base.matrix[:, layout.joint(k)] != 0, axis=1)
    if not np.all(determined):
        weak = [f"b{k} = {base.base_names[k]}" for k in np.flatnonzero(~determined)]
        source = ("from the description (the consistent fit's prior)" if consistent else
                  "mostly noise")
        notes.append(f"the logs hardly determine {len(weak)} of the {nb} base parameters "
                     f"(std above {100 * DETERMINED:g} % of their typical size): "
                     f"{', '.join(weak)}; their values are {source}; log a richer "
                     f"excitation (ctcgen excite)")
    segments, first = [], 0
    for x in sums:
        segments.append((first, first + len(x.plot_rows)))
        first += len(x.plot_rows)
    result = Identification(
        original=desc, description=identified, base=base, consistent=consistent, pi=pi,
        pi_b=pi_b, pi_b_ls=ls.x, pi_description=pi0, std=ls.std, sigma=ls.sigma,
        rms_description=_factor_rms(ls.joint_factors, ls.counts, b0),
        rms_ls=_factor_rms(ls.joint_factors, ls.counts, ls.x),
        rms=_factor_rms(ls.joint_factors, ls.counts, pi_b),
        cond=ls.cond, cond_unscaled=ls.cond_unscaled, samples=n,
        logs=tuple(smp.path for smp in samples),
        filters=tuple(smp.filter.text() for smp in samples),
        ignored=tuple(smp.ignored for smp in samples),
        t=np.concatenate([smp.t[x.plot_rows] for smp, x in zip(samples, sums)]),
        segments=tuple(segments), u=np.concatenate([x.plot_u for x in sums]), u_fit=u_fit,
        u_description=np.concatenate([x.plot_model for x in sums]),
        regularisation=regularisation, solver=solver, problems=tuple(problems),
        roundtrip_error=float(roundtrip), moved_whole=tuple(moved),
        seconds=time.perf_counter() - start, notes=tuple(notes), reading=tuple(reading),
        determined=determined, validation=validation)
    for note in notes:
        warnings.warn(note, IdentificationWarning, stacklevel=2)
    return result


#: Samples of the base regressor evaluated at once (times nq nb doubles per sample).
CHUNK_VALUES = 4_000_000
#: A filtered chunk is computed with this many periods of the cut-off of the log on
#: either side, which the Butterworth filter's transient (its slowest pole decays by
#: exp(-2.4) per period) leaves below roundoff: the same as filtering the whole log.
CHUNK_PERIODS = 16
#: A filtered chunk is at least this many margins long (the margins' cost is at most
#: 2 / CHUNK_MARGINS of the regressor's evaluations).
CHUNK_MARGINS = 8


#: The most samples (all logs together) whose efforts :class:`Identification` keeps
#: for the plot (``t``, ``u``, ``u_fit``, ``u_description``): beyond, every k-th kept
#: sample, so that a long log's result does not grow with it.
PLOT_SAMPLES = 10_000


@dataclass(frozen=True, eq=False)
class _Sums:
    """One log accumulated: ``factor`` (nq, nb + 1, nb + 1), per joint the R of the QR of
    [Y_j, u_j] over its used equations (Y_j its rows of the filtered base regressor);
    ``counts`` (nq,) those equations; ``kept`` the kept samples and ``squares`` (3, nq)
    the sums of squares of u, qd, qdd over them (:func:`parameter_scales`); ``effort``
    (3, nq) the sums over the used equations of m m, v m and v v, m the description's
    filtered effort and v the filtered u (:func:`_effort_notes`); the plotted samples:
    ``plot_rows`` (their rows in the log), ``plot_u``, ``plot_model`` (p, nq) the
    filtered u and the description's effort, ``plot_Y`` (p, nq, nb) the filtered Y_b."""

    factor: np.ndarray
    counts: np.ndarray
    kept: int
    squares: np.ndarray
    effort: np.ndarray
    plot_rows: np.ndarray
    plot_u: np.ndarray
    plot_model: np.ndarray
    plot_Y: np.ndarray


def _chunks(smp: Samples, nq: int, nb: int) -> tuple[int, int, int]:
    """The chunk length, the margin on either side and the number of kept samples."""
    kept = range(len(smp.t))[smp.keep]
    margin = 0 if smp.filter.cutoff is None else math.ceil(
        CHUNK_PERIODS * smp.filter.rate / smp.filter.cutoff)
    size = max(1024, CHUNK_VALUES // (nq * nb), CHUNK_MARGINS * margin)
    return size, margin, len(kept)


@dataclass(frozen=True, eq=False)
class _Chunk:
    """Kept samples [a, b) of a log (``rows`` in the log): ``Y`` the filtered nonzeros of
    Y_b (nnz, b - a) (``regressor``'s, time-last) and u (b - a, nq), the equations used
    (b - a, nq) bool, qd and qdd (b - a, nq)."""

    a: int
    b: int
    rows: slice
    Y: np.ndarray
    u: np.ndarray
    use: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    regressor: SparseRegressor

    def times(self, x: np.ndarray) -> np.ndarray:
        """Y_b x for x (nb,) or (nb, k): (b - a, nq) or (b - a, nq, k)."""
        reg = self.regressor
        xs = x.reshape(len(x), -1)
        out = np.empty((self.b - self.a, reg.nq, xs.shape[1]))
        for j, part in enumerate(reg.joints):
            out[:, j, :] = self.Y[part].T @ xs[reg.column[part]]
        return out.reshape(out.shape[:2] + x.shape[1:])


def _chunked(smp: Samples, regressor: SparseRegressor, nb: int, progress: Progress,
             what: str = "") -> Iterator[_Chunk]:
    """The kept samples of ``smp`` chunk by chunk (never the whole (N, nq, nb) Y_b, nor
    the whole log's estimates): each chunk's estimates (:meth:`Samples.rows`), Y_b's
    nonzeros and u with a margin on either side, low-passed (:meth:`Samples.smooth`, Y_b
    along its last axis), the chunk's rows kept; a progress line every tenth of a long
    log."""
    nq = smp.nq
    size, margin, count = _chunks(smp, nq, nb)
    first = range(len(smp.t))[smp.keep].start
    total = len(smp.t)
    chunks = max(1, math.ceil(count / size))
    start = time.perf_counter()
    for k, a in enumerate(range(0, count, size)):
        b = min(a + size, count)
        lo, hi = max(0, first + a - margin), min(total, first + b + margin)
        est = smp.rows(lo, hi)
        inner = slice(first + a - lo, first + b - lo)
        Y = smp.smooth(regressor.evaluate(est.q, est.qd, est.qdd), axis=-1)[:, inner]
        u = smp.smooth(smp.u[lo:hi])[inner]
        use = np.ones((b - a, nq), dtype=bool) if est.use is None else est.use[inner]
        yield _Chunk(a, b, slice(first + a, first + b), Y, u, use, est.qd[inner],
                     est.qdd[inner], regressor)
        if chunks > 4 and (k + 1) % max(1, chunks // 10) == 0:
            spent = time.perf_counter() - start
            bar = "#" * round(20 * b / count)
            progress.step(f"{smp.path}{what}: [{bar:<20}] {100 * b / count:3.0f} %, {b} of "
                          f"{count} samples, {spent:.0f} s, about {spent * (count - b) / b:.0f}"
                          f" s to go")


def _accumulate(smp: Samples, regressor: SparseRegressor, nb: int, b0: np.ndarray,
                progress: Progress, stride: int = 1) -> _Sums:
    """Y_b of ``smp`` in chunks (:func:`_chunked`), its kept rows folded into each joint's
    R factor by a QR update (over the joint's nonzero columns of Y_b only, then placed
    among all nb + 1); the sums of :class:`_Sums`, and every ``stride``-th kept sample
    for the plot."""
    nq = smp.nq
    compact = [np.zeros((p.stop - p.start + 1,) * 2) for p in regressor.joints]
    counts = np.zeros(nq, dtype=np.int64)
    squares = np.zeros((3, nq))
    effort = np.zeros((3, nq))
    count = _chunks(smp, nq, nb)[2]
    rows = np.arange(0, count, stride)  # the plotted kept samples
    plot_u, plot_model = np.empty((len(rows), nq)), np.empty((len(rows), nq))
    plot_Y = np.empty((len(rows), nq, nb))
    kept = 0
    for ch in _chunked(smp, regressor, nb, progress):
        kept += ch.b - ch.a
        model = ch.times(b0)
        counts += np.sum(ch.use, axis=0)
        squares += [_column_squares(x) for x in (smp.u[ch.rows], ch.qd, ch.qdd)]
        m, v = model * ch.use, ch.u * ch.use
        effort += [np.sum(m * m, axis=0), np.sum(v * m, axis=0), np.sum(v * v, axis=0)]
        for j, part in enumerate(regressor.joints):
            compact[j] = _r_update(compact[j], ch.Y[part], ch.u[:, j], ch.use[:, j])
        shown = slice(-(-ch.a // stride), -(-ch.b // stride))  # rows[shown] in [a, b)
        local = rows[shown] - ch.a
        plot_u[shown], plot_model[shown] = ch.u[local], model[local]
        plot_Y[shown] = regressor.dense(ch.Y[:, local])
    factor = np.zeros((nq, nb + 1, nb + 1))
    for j, (part, R) in enumerate(zip(regressor.joints, compact)):
        cols = np.append(regressor.column[part], nb)
        factor[j, :len(cols)][:, cols] = R
    first = range(len(smp.t))[smp.keep].start
    return _Sums(factor, counts, kept, squares, effort, first + rows, plot_u, plot_model,
                 plot_Y)


def _r_update(R: np.ndarray, Y: np.ndarray, u: np.ndarray, use: np.ndarray) -> np.ndarray:
    """The (k, k) R of the QR of [R; [Y^T, u] (rows not ``use``d zero)]: R (k, k), Y
    (k - 1, n) time-last, u and use (n,). The stack is assembled in Fortran order, as
    LAPACK's dgeqrf (SciPy's, numpy's without SciPy) reads it."""
    k, n = R.shape[0], len(u)
    A = np.empty((k + n, k), order="F")
    A[:k] = R
    np.multiply(Y.T, use[:, None], out=A[k:, :-1])
    np.multiply(u, use, out=A[k:, -1])
    try:
        from scipy.linalg.lapack import dgeqrf
    except ImportError:
        return _qr_r(A, k)
    qr, _, _, info = dgeqrf(A, overwrite_a=True)
    if info != 0:  # an argument LAPACK refused (not reached)
        return _qr_r(A, k)
    return np.triu(qr[:k])


def _column_squares(x: np.ndarray) -> np.ndarray:
    """The sum of squares of each column of ``x`` (n, k), (k,) (column by column:
    numpy's pairwise summation)."""
    return np.array([np.sum(x[:, j] ** 2) for j in range(x.shape[1])])


def _held_out(smp: Samples, regressor: SparseRegressor, b0: np.ndarray, pi_b: np.ndarray,
              progress: Progress) -> HeldOut:
    """The description's (``b0``) and the identified (``pi_b``) prediction error on the
    held-out ``smp``, over its used equations (as the fit's residuals are), chunk by
    chunk (:func:`_chunked`)."""
    both = np.column_stack([b0, pi_b])
    nq = smp.nq
    sums = np.zeros((3, nq))
    counts = np.zeros(nq, dtype=np.int64)
    for ch in _chunked(smp, regressor, len(b0), progress, " (held out)"):
        pred = ch.times(both)  # (b - a, nq, 2)
        sums += [np.sum(ch.u ** 2 * ch.use, axis=0),
                 np.sum((ch.u - pred[..., 0]) ** 2 * ch.use, axis=0),
                 np.sum((ch.u - pred[..., 1]) ** 2 * ch.use, axis=0)]
        counts += np.sum(ch.use, axis=0)
    rms = np.sqrt(sums / np.maximum(counts, 1))
    lines = smp.lines[smp.keep]
    return HeldOut(path=smp.path, samples=len(lines), rms_u=rms[0], rms_description=rms[1],
                   rms=rms[2], lines=(int(lines[0]), int(lines[-1])) if len(lines) else (0, 0))


def _split(lg: Log, fraction: float) -> tuple[Log, Log]:
    """``lg``'s first rows and its last ``fraction`` of them (at least one row each)."""
    cut = min(max(1, round(lg.n * (1.0 - fraction))), lg.n - 1)

    def rows(r: slice) -> Log:
        return dataclasses.replace(
            lg, t=lg.t[r], q=lg.q[r], u=lg.u[r], lines=lg.lines[r],
            qd=None if lg.qd is None else lg.qd[r], qdd=None if lg.qdd is None else lg.qdd[r])

    return rows(slice(0, cut)), rows(slice(cut, None))


def _qr_r(A: np.ndarray, k: int) -> np.ndarray:
    """The (k, k) R of A's QR (zero rows below when A has fewer rows)."""
    R = np.asarray(np.linalg.qr(A, mode="r"))
    if R.shape[0] < k:
        R = np.vstack([R, np.zeros((k - R.shape[0], A.shape[1]))])
    return R[:k]


def _factor_rms(factors: np.ndarray, counts: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Per joint, the RMS of u_j - Y_j x over its used equations, from its R factor of
    [Y_j, u_j]: ||[Y_j, u_j] [x; -1]|| = ||R_j [x; -1]||."""
    v = np.append(x, -1.0)
    return np.asarray(np.sqrt(np.sum((factors @ v) ** 2, axis=1) / np.maximum(counts, 1)))


#: A base parameter is determined by the logs when its standard deviation is at most
#: this fraction of its typical size (the base map applied to the consistent fit's
#: scales, :func:`parameter_scales`).
DETERMINED = 0.1


def _determined(ls: Any, base: BaseParameters, scales: np.ndarray) -> np.ndarray:
    """(nb,) bool: the base parameters whose std is within DETERMINED of their size."""
    typical = np.abs(base.matrix) @ scales
    return np.asarray(ls.std <= DETERMINED * typical)


#: A joint's logged effort more than this many times (or less than its inverse) the
#: description's prediction (least squares of one factor) is likely in other units.
EFFORT_FACTOR = 3.0


def _effort_notes(samples: Sequence[Samples], sums: Sequence[_Sums],
                  desc: RobotDescription) -> list[str]:
    """Warnings for a joint whose logged effort is off the description's prediction by a
    factor (units, a gear ratio, the motor side) or has the opposite sign."""
    notes = []
    for smp, x in zip(samples, sums):
        for k, j in enumerate(desc.actuated):
            mm, vm, vv = (float(e) for e in x.effort[:, k])
            if not mm > 0 or not vv > 0:
                continue
            factor = vm / mm
            # 1 - ||v - factor m||^2 / ||v||^2, from the sums
            fit = 1.0 - (vv - 2.0 * factor * vm + factor * factor * mm) / vv
            if fit < 0.5:  # the prediction does not explain the effort: no factor to judge
                continue
            col = f"u_{j.name}"
            if factor < 0:
                notes.append(f"{smp.path}: {col}: the effort is {factor:.3g} times the "
                             f"description's prediction: the opposite sign convention?")
            elif not 1.0 / EFFORT_FACTOR <= factor <= EFFORT_FACTOR:
                notes.append(f"{smp.path}: {col}: the effort is {factor:.3g} times the "
                             f"description's prediction: other units (mN m, N cm?), a gear "
                             f"ratio or the motor side, or a current?")
    return notes


def _base_regressor(form: Any) -> Any:
    """Y_b of the recursive formulation, evaluated by CasADi (no build, no compiler):
    (N, nq) arrays -> (N, nq, nb), dense (the tests' reference; :func:`identify` evaluates
    only its structural nonzeros, :mod:`ctcgen.commands.regressor`). Batches of BATCH
    samples go through one mapped Function, written straight into numpy's memory
    (``Function.buffer``, CasADi 3.6+; the DM interface otherwise)."""
    import casadi as ca

    nq = form.model.nq
    q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("qdd", nq)
    expr = ca.densify(form.base_regressor(q, qd, qdd))
    try:
        f = ca.Function("Yb", [q, qd, qdd], [expr], {"cse": True})
    except RuntimeError:  # an older CasADi without the option
        f = ca.Function("Yb", [q, qd, qdd], [expr])
    nb = f.size2_out(0)
    maps: dict[int, Any] = {}

    def batch(m: int) -> Any:
        if m not in maps:
            fm = f.map(m)
            if hasattr(fm, "buffer"):
                maps[m] = (fm, *fm.buffer())
            else:
                maps[m] = (fm, None, None)
        return maps[m]

    def evaluate(qv: np.ndarray, qdv: np.ndarray, qddv: np.ndarray) -> np.ndarray:
        out = np.empty((len(qv), nq, nb))
        for s in range(0, len(qv), BATCH):
            m = min(BATCH, len(qv) - s)
            fm, buf, run = batch(m)
            if buf is None:
                Y = np.array(fm(qv[s:s + m].T, qdv[s:s + m].T, qddv[s:s + m].T))  # (nq, m nb)
                out[s:s + m] = Y.reshape(nq, m, nb).transpose(1, 0, 2)
                continue
            # (m, nq) row-major is the (nq, m) column-major matrix CasADi reads
            args = [np.ascontiguousarray(x[s:s + m], dtype=float) for x in (qv, qdv, qddv)]
            res = np.empty(nq * nb * m)
            for i, x in enumerate(args):
                buf.set_arg(i, memoryview(x))  # type: ignore[arg-type]
            buf.set_res(0, memoryview(res))  # type: ignore[arg-type]
            run()
            out[s:s + m] = res.reshape(m, nb, nq).transpose(0, 2, 1)
        return out
    return evaluate


#: Samples per evaluation of the mapped base regressor.
BATCH = 4096


@dataclass(frozen=True, eq=False)
class _LeastSquares:
    x: np.ndarray  # pi_b (nb,)
    std: np.ndarray  # (nb,)
    sigma: np.ndarray  # per joint (nq,)
    cond: float
    cond_unscaled: float
    R: np.ndarray  # R of the QR of the weighted, column-scaled regressor (nb, nb)
    c: np.ndarray  # Q^T (W u) (nb,)
    scale: np.ndarray  # the column norms (nb,)
    norm: float  # ||W u||
    joint_factors: np.ndarray  # (nq, nb + 1, nb + 1): per joint the R of [Y_j, u_j], all logs
    counts: np.ndarray  # (nq,) the equations used per joint
    live: np.ndarray  # (nb,) bool: the base parameters the logs move (R, c, scale: these)


def _weighted_least_squares(factors: Sequence[np.ndarray], correlation: Sequence[float],
                            counts: np.ndarray, base: BaseParameters,
                            fallback: np.ndarray) -> _LeastSquares:
    """OLS, then WLS with joint j's rows weighted by 1 / sigma_j, from the accumulated
    factors: per log (nq, nb + 1, nb + 1), per joint the R of the QR of [Y_j, u_j] over
    its used equations (the others weigh 0), which gives every sum of squares of the
    rows' combinations: ||[Y_j, u_j] v|| = ||R_j v||. ``correlation``: per log, how many
    consecutive samples share one sample's worth of noise (1 for logs used as they are;
    rate / (2 cutoff) for low-passed ones, whose residuals are correlated over that many
    samples): the covariance is the sandwich (A^T A)^-1 (sum_k c_k a_k^T a_k) (A^T A)^-1
    s^2, which is s^2 (A^T A)^-1 for independent samples. ``counts`` (nq,): the
    equations used per joint."""
    nq, nb = factors[0].shape[0], factors[0].shape[1] - 1
    joint = np.stack([_qr_r(np.vstack([F[j] for F in factors]), nb + 1) for j in range(nq)])
    # base parameters whose regressor column is zero in every used equation: not
    # determined at all; least squares keeps the description's value for them
    live = np.linalg.norm(joint[:, :, :nb].reshape(-1, nb), axis=0) > 0
    if not np.any(live):
        raise IdentificationError("the logs do not move the robot at all (every regressor "
                                  "column is zero): log a trajectory that excites every "
                                  "joint (position, velocity and acceleration)")
    cols = np.append(np.flatnonzero(live), nb)
    fixed = np.where(live, 0.0, fallback)
    joint = joint[:, :, cols]
    names = tuple(f"b{k} = {base.base_names[k]}" for k in np.flatnonzero(live))
    x0 = _solve(joint.reshape(-1, len(cols)), names)[0]
    v0 = np.append(x0, -1.0)
    dof = np.maximum(counts - nb / nq, 1.0)
    sigma = np.sqrt(np.sum((joint @ v0) ** 2, axis=1) / dof)
    u_rms = np.sqrt(np.sum(joint[:, :, -1] ** 2, axis=1) / np.maximum(counts, 1))
    floor = SIGMA_FLOOR * max(float(np.max(u_rms)), np.finfo(float).tiny)
    sigma = np.maximum(sigma, floor)
    n_live = len(cols) - 1
    weighted = (joint / sigma[:, None, None]).reshape(-1, n_live + 1)
    x, scale, R, c, Vt, sv = _solve(weighted, names)
    v = np.append(x, -1.0)
    s2 = float(np.sum((weighted @ v) ** 2)) / max(int(np.sum(counts)) - n_live, 1)
    inverse = (Vt.T / sv ** 2) @ Vt  # ((A S^-1)^T (A S^-1))^-1
    meat = np.zeros((n_live, n_live))
    for F, cor in zip(factors, correlation):
        for j in range(nq):
            G = F[j][:, cols[:-1]] / (sigma[j] * scale)
            meat += cor * (G.T @ G)
    cov = inverse @ meat @ inverse / np.outer(scale, scale)
    std = np.full(nb, np.inf)
    std[live] = np.sqrt(s2 * np.diag(cov))
    full = fixed.copy()
    full[live] = x
    unscaled = np.linalg.svd(R * scale, compute_uv=False)
    # the factors over every base parameter (dead columns zero) for the residuals
    every = np.zeros((nq, nb + 1, nb + 1))
    every[:, :, cols] = joint
    return _LeastSquares(full, std, sigma, float(sv[0] / sv[-1]),
                         float(unscaled[0] / unscaled[-1]), R, c, scale,
                         float(np.linalg.norm(weighted[:, n_live])), every,
                         np.asarray(counts), live)


def _solve(Ab: np.ndarray, names: Sequence[str]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of [A, b] (rows of the problem, or stacked R factors of them) with
    A's columns scaled to unit norm (S), by QR then the SVD of R; refuses a
    rank-deficient (not excited) regressor, naming every base parameter of the
    directions it does not determine. Returns x, the column norms, R and Q^T b of
    A S^-1 = Q R, and the SVD's V^T and singular values."""
    A, b = Ab[:, :-1], Ab[:, -1]
    scale = np.linalg.norm(A, axis=0)
    # QR of [A S^-1, b] without forming Q: its R holds R and Q^T b in its last column
    Rb = np.asarray(np.linalg.qr(np.column_stack([A / scale, b]), mode="r"))
    R, c = Rb[:-1, :-1], Rb[:-1, -1]
    U, sv, Vt = np.linalg.svd(R)
    cond = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
    if cond > MAX_CONDITION:
        null = Vt[sv < sv[0] / MAX_CONDITION]  # the directions the logs do not determine
        share = np.sqrt(np.sum(null ** 2, axis=0))
        weak = [k for k in np.argsort(-share) if share[k] > 0.1] or [int(np.argmax(share))]
        listed = ", ".join(names[k] for k in sorted(weak))
        raise IdentificationError(f"the logs do not determine the base parameters: the "
                                  f"condition number of the column-scaled regressor is "
                                  f"{cond:.3g} (over {MAX_CONDITION:g}); not determined "
                                  f"({len(weak)} of {len(sv)}): {listed}; log a richer "
                                  f"excitation trajectory")
    x = (Vt.T @ ((U.T @ c) / sv)) / scale
    return x, scale, R, c, Vt, sv


def parameter_scales(desc: RobotDescription, pi0: np.ndarray,
                     samples: Sequence[Samples], rms: np.ndarray | None = None) -> np.ndarray:
    """D^-1 of the consistent fit, (np,): a typical size of each parameter. Body i:
    m_i (at least 1/10 of the mean body mass), m_i L, m_i L^2 with L the robot's length
    scale (the largest joint offset or COM distance, 1 m when there is none); joint j:
    U_j / rms(qd_j), U_j, U_j / rms(qdd_j) with U_j the RMS of its logged effort."""
    nq = desc.nq
    layout = Layout(nq)
    masses = pi0[0:layout.n_body:layout.BODY]
    mean = float(np.mean(masses)) if np.any(masses > 0) else 1.0
    lengths = [float(np.linalg.norm(j.xyz)) for j in desc.joints]
    lengths += [float(np.linalg.norm(lk.com)) for lk in desc.links]
    length = max(lengths, default=0.0) or 1.0
    out = np.empty(layout.n_params)
    for i in range(nq):
        m = max(float(masses[i]), 0.1 * mean)
        out[layout.body(i)] = [m, m * length, m * length, m * length] + [m * length ** 2] * 6
    if rms is None:
        rms = np.array([np.sqrt(_column_squares(np.concatenate(
            [getattr(s, name)[s.keep] for s in samples])) / sum(len(s.t[s.keep]) for s in samples))
            for name in ("u", "qd", "qdd")])
    tiny = np.finfo(float).tiny
    for j in range(nq):
        U, v, a = (max(float(x), tiny) for x in rms[:, j])
        out[layout.joint(j)] = [U / v, U, U / a]
    return out


def _min_change(B: np.ndarray, scales: np.ndarray, db: np.ndarray) -> np.ndarray:
    """The change of pi with the smallest scaled norm ||D dpi|| that changes pi_b by
    ``db``: D^-1 (B D^-1)^+ db."""
    return scales * (np.linalg.pinv(B * scales) @ db)


def pseudo_inertia(p: np.ndarray) -> np.ndarray:
    """The 4 x 4 pseudo-inertia J = [[tr(I)/2 1 - I, h], [h^T, m]] of a body's ten
    parameters (m, h, I about the origin; :data:`ctcgen.model.recursive.BODY_PARAMETERS`'
    order). J is positive semi-definite exactly for physical bodies (Wensing et al.
    2017: J = integral of [x; 1][x; 1]^T dm)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = p
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def _consistent_fit(ls: _LeastSquares, base: BaseParameters, pi0: np.ndarray,
                    scales: np.ndarray, regularisation: float,
                    desc: RobotDescription) -> tuple[np.ndarray, str]:
    try:
        import cvxpy as cp
    except ImportError:
        raise CtcgenError("the consistent fit needs cvxpy: pip install 'ctcgen[identify]' "
                          "(or identify with --no-consistent)") from None
    nq, npar = desc.nq, len(pi0)
    delta = cp.Variable(npar)  # D (pi - pi0), dimensionless
    pi = pi0 + cp.multiply(scales, delta)
    M = ls.R @ np.diag(ls.scale) @ base.matrix[ls.live]  # data term: M pi - c
    objective = cp.norm(cp.hstack([M @ pi - ls.c, np.sqrt(regularisation) * delta]), 2)
    length = scales[1] / scales[0]
    T = np.diag([1.0 / length] * 3 + [1.0])
    # J_i scaled by T J_i T / m_i (entries of order 1), as a (16, 10) map of pi_i
    E = np.stack([(T @ pseudo_inertia(e) @ T).ravel(order="F") for e in np.eye(10)], axis=1)
    constraints = []
    layout = Layout(nq)
    for i in range(nq):
        body = layout.body(i)
        J = cp.reshape(E @ pi[body] / scales[body.start], (4, 4), order="F")
        constraints += [(J + J.T) / 2 >> MARGIN * np.eye(4), pi[body.start] >= 0]
    constraints.append(pi[layout.n_body:] >= 0)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    installed = cp.installed_solvers()
    solver = "CLARABEL" if "CLARABEL" in installed else "SCS"
    options: dict[str, Any] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-8,
                               "max_iter": 500} if solver == "CLARABEL" else {"eps": 1e-9}
    import warnings

    try:
        with warnings.catch_warnings():  # "may be inaccurate": the status says it, below
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **options)
    except cp.error.SolverError as exc:
        raise IdentificationError(f"the consistent fit failed: {solver}: {exc}") from None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or delta.value is None:
        raise IdentificationError(f"the consistent fit failed: {solver} ended {problem.status}; "
                                  "identify with --no-consistent to see the least-squares fit")
    out = pi0 + scales * np.asarray(delta.value)
    joints = out[layout.n_body:]
    joints[joints < 0] = 0.0  # roundoff of the solver below the bound
    return out, f"{solver.capitalize()}, {problem.status.replace('_', ' ')}"


def _scaled_pseudo_inertia_map(scales: np.ndarray, body: slice) -> tuple[np.ndarray, float]:
    """T and the mass scale of the consistent fit's scaled pseudo-inertia T J T / m."""
    length = scales[1] / scales[0]
    return np.diag([1.0 / length] * 3 + [1.0]), float(scales[body.start])


def project_physical(pi: np.ndarray, scales: np.ndarray, margin: float = MARGIN
                     ) -> tuple[np.ndarray, list[str]]:
    """``pi`` with each body's scaled pseudo-inertia T J_i T / m_i (as the consistent fit
    scales it, ``scales`` from :func:`parameter_scales`) projected onto {J >= margin}:
    its eigenvalues below ``2 margin`` raised to it (the nearest such matrix in the
    Frobenius norm), and negative friction and armature set to 0. Returns the projected
    pi and the bodies changed ("b<i> by <distance>", the scaled distance): none when pi
    is physical with the margin. A solver's solution on the cone's boundary is only
    roundoff away; a least-squares pi may be far."""
    nq = (len(pi)) // 13
    layout = Layout(nq)
    out = pi.copy()
    moved: list[str] = []
    for i in range(nq):
        body = layout.body(i)
        T, m = _scaled_pseudo_inertia_map(scales, body)
        J = T @ pseudo_inertia(out[body]) @ T / m
        w, V = np.linalg.eigh(0.5 * (J + J.T))
        if w[0] >= margin:
            continue
        Jp = (V * np.maximum(w, 2.0 * margin)) @ V.T
        Ti = np.linalg.inv(T)
        J = Ti @ (0.5 * (Jp + Jp.T)) @ Ti * m
        sigma = J[:3, :3]
        inertia = np.trace(sigma) * np.eye(3) - sigma
        out[body] = [J[3, 3], J[0, 3], J[1, 3], J[2, 3], inertia[0, 0], inertia[0, 1],
                     inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2]]
        moved.append(f"{i} ({float(np.linalg.norm(Jp - (V * w) @ V.T)):.3g})")
    joints = out[layout.n_body:]
    negative = joints < 0
    if np.any(negative):
        joints[negative] = 0.0
        moved.append("friction and armature")
    return out, moved


def with_parameters(desc: RobotDescription, pi: np.ndarray
                    ) -> tuple[RobotDescription | None, list[str], list[str]]:
    """``desc`` with the dynamic parameters ``pi`` (np,): the description (None when pi
    is not physical), the problems found, and the bodies written whole onto their
    moving link (see the module doc)."""
    from ..model.recursive import dynamic_parameters, merged_bodies

    layout = Layout(desc.nq)
    bodies = merged_bodies(desc)
    owner: dict[str, int] = {WORLD: -1, desc.root: -1}
    for j in desc.joints:
        owner[j.child] = owner[j.parent] if j.type == "fixed" else j.index
    links = {lk.name: lk for lk in desc.links}
    problems, moved = [], []
    for i, body in enumerate(bodies):
        new = pi[layout.body(i)]
        moving = links[body.link]
        own = _link_parameters(moving)
        tried = own + new - dynamic_parameters(body)
        link = _link(moving, tried)
        if link is None:
            link = _link(moving, new)
            if link is None:
                problems.append(f"body {body.link!r}: mass {new[0]:.4g}, pseudo-inertia "
                                f"eigenvalues {_eigs(new)}")
                continue
            moved.append(body.link)
            for name, k in owner.items():
                if k == i and name != body.link and name in links:
                    links[name] = dataclasses.replace(links[name], mass=0.0, com=(0.0, 0.0, 0.0),
                                                      inertia=(0.0,) * 6)
        links[body.link] = link
    joints: list[Joint] = []
    for j in desc.joints:
        if j.type == "fixed":
            joints.append(j)
            continue
        v, c, a = pi[layout.joint(j.index)]
        for what, x in (("viscous", v), ("coulomb", c), ("armature", a)):
            if x < 0:
                problems.append(f"joint {j.name!r}: {what} {x:.4g} < 0")
        joints.append(dataclasses.replace(j, viscous=float(v), coulomb=float(c),
                                          armature=float(a)))
    if problems:
        return None, problems, moved
    return (dataclasses.replace(desc, links=tuple(links[lk.name] for lk in desc.links),
                                joints=tuple(joints)), problems, moved)


def _link_parameters(lk: Link) -> np.ndarray:
    """The ten dynamic parameters of one link in its own frame."""
    c = np.array(lk.com)
    Io = lk.inertia_matrix() + lk.mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([lk.mass, *(lk.mass * c), Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2],
                     Io[2, 2]])


def _eigs(p: np.ndarray) -> str:
    return "[" + ", ".join(f"{e:.3g}" for e in np.linalg.eigvalsh(pseudo_inertia(p))) + "]"


def _link(lk: Link, p: np.ndarray) -> Link | None:
    """The link with the ten parameters ``p`` (its frame), or None when they are not a
    physical body that the description accepts without a warning (mass > 0, inertia
    about the COM positive semi-definite and within the triangle inequalities, the
    tolerances of :mod:`ctcgen.description.validation`). A body's pseudo-inertia J >= 0 implies
    both; a moving link alone, the body less the links fixed to it, need not satisfy
    the second."""
    m = float(p[0])
    if m <= 0:
        return None
    c = p[1:4] / m
    _, ixy, _, ixz, iyz, _ = p[4:]
    Io = np.array([[p[4], ixy, ixz], [ixy, p[6], iyz], [ixz, iyz, p[9]]])
    Ic = Io - m * (c @ c * np.eye(3) - np.outer(c, c))
    Ic = 0.5 * (Ic + Ic.T)
    eig = np.linalg.eigvalsh(Ic)
    tol = 1e-12 * max(1.0, float(np.max(np.abs(eig))))
    if eig[0] < -tol or eig[0] + eig[1] < eig[2] - tol:
        return None
    return dataclasses.replace(lk, mass=m, com=(float(c[0]), float(c[1]), float(c[2])),
                               inertia=(float(Ic[0, 0]), float(Ic[1, 1]), float(Ic[2, 2]),
                                        float(Ic[0, 1]), float(Ic[0, 2]), float(Ic[1, 2])))


def _check_roundtrip(identified: RobotDescription, pi: np.ndarray, desc: RobotDescription
                     ) -> tuple[RobotDescription, float]:
    """Load the YAML of ``identified`` back: it must be a valid description whose pi is
    ``pi``; returns the loaded description and the relative difference of pi."""
    import warnings

    from ..core.errors import DescriptionError
    from ..description.yaml_format import parse_description, to_yaml
    from ..model.recursive import RecursiveFormulation

    text = to_yaml(identified)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = parse_description(text, f"{desc.name} (identified)")
    except DescriptionError as exc:
        raise IdentificationError(f"the identified description is not valid: {exc}; identify "
                                  "with the consistent fit (--consistent)") from None
    back = RecursiveFormulation.of(loaded).parameters()
    floor = 1e-6 * max(float(np.max(np.abs(pi))), np.finfo(float).tiny)
    err = float(np.max(np.abs(back - pi) / np.maximum(np.abs(pi), floor)))
    return dataclasses.replace(loaded, source=desc.source), err


__all__ = ["IDENTIFIED_MARKER", "REGULARISATION", "Identification", "IdentificationWarning",
           "identify", "parameter_scales", "project_physical", "pseudo_inertia",
           "with_parameters"]
