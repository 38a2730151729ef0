"""Payload identification: a robot's model kept, the ten inertial parameters of a rigid
payload on one of its links fitted to a log.

With the robot's pi known (the description as given, or an identified one) the effort
it does not explain is the payload's, linear in the payload's ten parameters::

    u - Y(q, qd, qdd) pi_robot = Y_L(q, qd, qdd) pi_payload

Y is the full regressor (:meth:`ctcgen.model.recursive.RecursiveFormulation.regressor`;
friction and armature are the robot's) and Y_L its ten columns of the body that the
link L belongs to (L itself, or the body it is merged into by fixed joints, e.g. a tool
flange). pi_payload = (m, m c, I about L's origin) in L's frame (the order of
:data:`ctcgen.model.recursive.BODY_PARAMETERS`): the body frame's columns times the
linear map T_L of a rigid body's parameters from L's frame to the body's (the
pseudo-inertia transforms as J_body = X J_L X^T, X = [[R, p], [0, 1]] L's pose in the
body).

The fit, per log :func:`ctcgen.commands.logs.estimate` (the same filters as
:func:`ctcgen.commands.identify.identify`: the low-pass on u and on the regressor's
columns, the velocity-reversal rows left out):

1. Least squares, then weighted least squares with joint j's rows weighted by
   1 / sigma_j (its residual standard deviation); the standard error of each parameter
   from the sandwich covariance that counts a low-passed log's residuals as correlated
   over rate / (2 cutoff) samples (as identify does).
2. Unless ``consistent=False``: the physically consistent fit, the pseudo-inertia
   J(pi_payload) positive semi-definite (Wensing, Kim and Slotine 2017) with a margin
   (a convex problem, cvxpy with Clarabel)::

       minimise || W (Y_L pi - r) ||^2 + lambda || D pi ||^2   subject to  T J(pi) T / m_s >= MARGIN

   D^-1 the typical sizes (m_s, m_s L_s, m_s L_s^2) of the parameters and lambda = 1:
   a prior of "no payload" worth one sample's residual, which the data outweigh in
   every direction they excite; it fills in only the directions the log leaves free.
   With ``consistent=False`` the least-squares pi is projected onto {J >= MARGIN} where
   it is not physical (with a warning).

A parameter is *determined* when its standard error is at most DETERMINED (10 %) of its
typical size (:func:`_typical` of a ridge estimate: its mass, first moment and largest
principal moment, with floors from the robot's mass and length scale); each one that is
not gets a warning, and a log that determines none of the ten is an error.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..core.errors import CtcgenError, IdentificationError, LogError
from ..core.progress import Progress
from ..description.overlay import LoggedEffort
from ..description.robot import RobotDescription
from ..description.validation import payload_problem
from .bags import DEFAULT_TOPIC, EffortConvention, read_logs
from .identify import IDENTIFIED_MARKER, REGULARISATION, IdentificationWarning, pseudo_inertia
from .logs import CUTOFF_FRACTION, Log, Samples, automatic_cutoff, check_log, estimate

#: The payload's parameters in pi's order (:data:`ctcgen.model.recursive.BODY_PARAMETERS`),
#: in the payload link's frame, the inertia about its origin.
PAYLOAD_PARAMETERS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
#: A parameter is determined when its standard error is at most this share of its
#: typical size.
DETERMINED = 0.1
#: The typical payload mass is at least this share of the robot's mass.
MASS_FLOOR = 0.01
#: The typical payload length is this share of the robot's length scale (the largest
#: joint offset or link COM distance), or the estimated |c| when larger.
LENGTH_SHARE = 0.1
#: The consistent fit's scaled pseudo-inertia T J T / m_s must exceed this (positive
#: definite by a margin above the solver's roundoff: the written inertia is valid).
MARGIN = 1e-9
#: Directions of the column-scaled regressor whose singular value is below the largest
#: over this are not excited at all (their parameters' standard errors are infinite).
MAX_CONDITION = 1e10
#: Without --cutoff, a log is low-passed at this many times the automatic cut-off of
#: identify (:func:`ctcgen.commands.logs.automatic_cutoff`, 5 times the band of q).
#: The payload's share of u is small, so the robot's own effort must be predicted to
#: a small fraction of it: the Savitzky-Golay window (half a period of the cut-off)
#: biases qdd at the top of the band, which the payload's fit would absorb (the UR5 with
#: a 1.2 kg tool, 3 s: mass 1.9 % off at 1x, 0.4 % at 2x; beyond about 3x the noise of q
#: differentiated twice dominates; bench/payload_accuracy.py).
CUTOFF_SCALE = 2.0
#: Samples of the regressor evaluated at once.
BATCH = 4096


@dataclass(frozen=True, eq=False)
class PayloadFit:
    """The result of :func:`identify_payload`. ``pi``, ``pi_ls``, ``std`` (10,): the
    payload's parameters (:data:`PAYLOAD_PARAMETERS`, frame of ``link``) as fitted
    (physically consistent unless ``consistent`` is False), by weighted least squares,
    and the least squares' standard errors (inf: not excited at all); ``determined``
    (10,) bool; ``typical`` (10,) the sizes they are judged against. ``body``: the index
    of the body (the actuated joint) that ``link`` belongs to, ``body_link`` its frame's
    link and ``pose`` (R, p) ``link``'s frame in it. Per joint (nq,): the residual RMS
    without the payload (the robot's model alone), with it, and sigma_j."""

    robot: RobotDescription
    link: str
    body: int
    body_link: str
    pose: tuple[np.ndarray, np.ndarray]
    pi: np.ndarray
    pi_ls: np.ndarray
    std: np.ndarray
    determined: np.ndarray
    typical: np.ndarray
    consistent: bool
    solver: str
    rms_robot: np.ndarray
    rms: np.ndarray
    sigma: np.ndarray
    cond: float
    samples: int
    logs: tuple[str, ...]
    filters: tuple[str, ...]
    notes: tuple[str, ...]
    reading: tuple[str, ...] = ()
    seconds: float = 0.0
    #: (10, 10) the least squares' covariance of pi (link frame; None: not known)
    cov: np.ndarray | None = None

    parameter_names = PAYLOAD_PARAMETERS

    # ---------------------------------------------------------------- the payload

    @property
    def mass(self) -> float:
        """The payload's mass [kg]."""
        return float(self.pi[0])

    def com(self, frame: str = "link") -> np.ndarray:
        """Its centre of mass (3,) [m] in ``link``'s frame ("link") or its body's
        ("body", what ``params_add_payload`` takes)."""
        return rigid_body(self._pi(frame))[1]

    def inertia(self, frame: str = "link") -> np.ndarray:
        """Its inertia about its centre of mass (6,) ixx iyy izz ixy ixz iyz [kg m^2], in
        ``link``'s axes ("link") or its body's ("body")."""
        return rigid_body(self._pi(frame))[2]

    def _pi(self, frame: str) -> np.ndarray:
        if frame == "link":
            return self.pi
        if frame == "body":
            return np.asarray(to_body(*self.pose) @ self.pi)
        raise ValueError(f"frame must be 'link' or 'body', got {frame!r}")

    def std_rigid(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Standard errors of mass, com (3,) and inertia about the com (6,), link frame:
        the least squares' covariance carried through (m, h, I_o) -> (m, c, I_c) to
        first order (inf where a parameter is not excited)."""
        cov = self.cov
        if cov is None:
            return math.inf, np.full(3, np.inf), np.full(6, np.inf)
        G = _rigid_jacobian(self.pi)
        var = np.einsum("ij,jk,ik->i", G, cov, G)
        std = np.sqrt(np.maximum(var, 0.0))
        std[np.any((G != 0) & ~np.isfinite(self.std), axis=1)] = np.inf  # not excited
        return float(std[0]), std[1:4], std[4:]

    # ------------------------------------------------------------------ outputs

    def arguments(self) -> str:
        """The payload as ``Kernel.add_payload``'s and ``NAME_params_add_payload``'s
        arguments (body frame), one line each."""
        m, c, inertia = self.mass, self.com("body"), self.inertia("body")
        py = (f"k.add_payload({self.body_link!r}, {m:.9g}, com=[{_list(c)}], "
              f"inertia=[{_list(inertia)}])")
        name = self.robot.name
        cc = (f"{name}_params_add_payload(&p, {self.body}, {m:.9g}, "
              f"(const double[3]){{{_list(c)}}}, (const double[6]){{{_list(inertia)}}});")
        return f"{py}\n{cc}"

    def overlay_text(self) -> str:
        """An overlay (``build --overlay``) that adds the payload to ``link`` as a fixed
        link (:mod:`ctcgen.description.overlay`, ``payloads``), link frame."""
        c, inertia = self.com("link"), self.inertia("link")
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        logs = ", ".join(Path(p).name for p in self.logs)
        warn = [f"#   {n}" for n in self.notes if "not determined" in n]
        head = [f"# {IDENTIFIED_MARKER} {__version__}: a payload on {self.link!r} of "
                f"{self.robot.name} ({Path(self.robot.source).name}) from {logs} "
                f"({self.samples} samples).",
                f"# Apply it with: ctcgen build {Path(self.robot.source).name} --overlay "
                "THIS.yaml (the description's own values are unchanged)."]
        if warn:
            head += ["# Not determined by the log (from the prior, see the report):", *warn]
        inertia_text = ", ".join(f"{k}: {v:.9g}" for k, v in zip(keys, inertia))
        return "\n".join([*head, "payloads:", f"  - link: {_yaml_name(self.link)}",
                          f"    mass: {self.mass:.9g}", f"    com: [{_list(c)}]",
                          f"    inertia: {{{inertia_text}}}"]) + "\n"

    def write_overlay(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`overlay_text` to ``path`` (atomically)."""
        from ..core.files import atomic_write

        text = self.overlay_text()
        atomic_write(path, lambda fh: fh.write(text))

    def report(self, digits: int = 6) -> str:
        """The report (markdown): the data, per parameter estimate +- standard error and
        whether the log determines it, per joint the residual RMS, the payload as
        arguments and as an overlay, the warnings."""
        joints = self.robot.joint_names
        units = [j.effort_unit for j in self.robot.actuated]
        fit = (f"physically consistent (pseudo-inertia positive semi-definite; cvxpy + "
               f"{self.solver}, lambda {REGULARISATION:g})" if self.consistent else
               "weighted least squares only (--no-consistent), projected onto physical "
               "values where it is not physical")
        where = (f"`{self.link}`" if self.link == self.body_link else
                 f"`{self.link}` (fixed to `{self.body_link}`, the body of joint "
                 f"`{joints[self.body]}`)")
        out = [f"# Payload on {self.link} of {self.robot.name}", "",
               f"- robot: `{Path(self.robot.source).name}` (its parameters kept, friction "
               f"and armature included)",
               f"- payload link: {where}",
               f"- logs: {', '.join(f'`{Path(p).name}`' for p in self.logs)}",
               *(f"- {n}" for n in self.reading),
               f"- samples used: {self.samples} ({self.samples * len(joints)} equations, 10 "
               "unknowns)"]
        out += [f"- `{Path(p).name}`: filter: {f}" for p, f in zip(self.logs, self.filters)]
        out += [f"- condition number of the payload's regressor (rows weighted by 1/sigma_j, "
                f"columns scaled to unit norm): {self.cond:.4g}",
                f"- fit: {fit}", f"- took {self.seconds:.2f} s", ""]
        if self.notes:
            out += ["## Warnings", ""] + [f"- {n}" for n in self.notes] + [""]
        out += ["## The payload's parameters", "",
                f"Frame of `{self.link}`; I about its origin. Determined: standard error "
                f"at most {100 * DETERMINED:g} % of the typical size.", "",
                "| parameter | estimate | std | least squares | typical size | determined |",
                "|---|---|---|---|---|---|"]
        for k, name in enumerate(PAYLOAD_PARAMETERS):
            det = "yes" if self.determined[k] else "**no**"
            out.append(f"| {name} | {self.pi[k]:.{digits}g} | {self.std[k]:.3g} | "
                       f"{self.pi_ls[k]:.{digits}g} | {self.typical[k]:.3g} | {det} |")
        sm, sc, si = self.std_rigid()
        c, inertia = self.com("link"), self.inertia("link")
        out += ["", "As a rigid body (link frame; inertia about its centre of mass, "
                    "ixx iyy izz ixy ixz iyz; std to first order):", "",
                f"- mass: {self.mass:.{digits}g} +- {sm:.3g} kg",
                f"- com: [{_list(c, digits)}] +- [{_list(sc, 3)}] m",
                f"- inertia: [{_list(inertia, digits)}] +- [{_list(si, 3)}] kg m^2", "",
                "## Residual RMS per joint", "",
                "| joint | unit | robot alone | with the payload | sigma_j |",
                "|---|---|---|---|---|"]
        for k, j in enumerate(joints):
            out.append(f"| {j} | {units[k]} | {self.rms_robot[k]:.{digits}g} | "
                       f"{self.rms[k]:.{digits}g} | {self.sigma[k]:.{digits}g} |")
        out += ["", "## Use it", "",
                f"At run time (a `--params runtime` build; body frame of `{self.body_link}`):",
                "", "```", self.arguments(), "```", "",
                "As an overlay (`ctcgen build ROBOT --overlay PAYLOAD.yaml`):", "",
                "```yaml", self.overlay_text().rstrip("\n"), "```"]
        return "\n".join(out) + "\n"

    def write_report(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`report` to ``path`` (atomically)."""
        from ..core.files import atomic_write

        text = self.report()
        atomic_write(path, lambda fh: fh.write(text))


def _list(v: Any, digits: int = 9) -> str:
    return ", ".join(f"{float(x):.{digits}g}" for x in v)


def _yaml_name(name: str) -> str:
    import json

    return name if name.replace("_", "").isalnum() else json.dumps(name)


# --------------------------------------------------------------- rigid-body algebra


def from_pseudo_inertia(J: np.ndarray) -> np.ndarray:
    """The ten parameters (:data:`PAYLOAD_PARAMETERS`) of a pseudo-inertia J (4, 4), the
    inverse of :func:`ctcgen.commands.identify.pseudo_inertia`."""
    sigma = 0.5 * (J[:3, :3] + J[:3, :3].T)
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([J[3, 3], J[0, 3], J[1, 3], J[2, 3], inertia[0, 0], inertia[0, 1],
                     inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def to_body(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """T (10, 10): a rigid body's ten parameters in a frame with pose (R, p) in the body
    frame (x_body = R x + p) -> the same body's in the body frame; linear, since the
    pseudo-inertia transforms as J_body = X J X^T with X = [[R, p], [0, 1]]."""
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return np.stack([from_pseudo_inertia(X @ pseudo_inertia(e) @ X.T) for e in np.eye(10)],
                    axis=1)


def rigid_body(pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, com (3,), inertia about the com (6,) ixx iyy izz ixy ixz iyz) of the ten
    parameters ``pi``; com and inertia 0 for a massless pi."""
    m = float(pi[0])
    if not m > 0:
        return m, np.zeros(3), np.zeros(6)
    c = pi[1:4] / m
    _, ixy, _, ixz, iyz, _ = pi[4:]
    Io = np.array([[pi[4], ixy, ixz], [ixy, pi[6], iyz], [ixz, iyz, pi[9]]])
    Ic = Io - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, c, np.array([Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]])


def _rigid_jacobian(pi: np.ndarray) -> np.ndarray:
    """d (m, c, I_c) / d pi (10, 10) by central differences."""
    def flat(x: np.ndarray) -> np.ndarray:
        m, c, inertia = rigid_body(x)
        return np.concatenate([[m], c, inertia])

    G = np.empty((10, 10))
    for k in range(10):
        h = 1e-6 * max(abs(float(pi[k])), 1e-6 * max(abs(float(pi[0])), 1e-9))
        e = np.zeros(10)
        e[k] = h
        G[:, k] = (flat(pi + e) - flat(pi - e)) / (2 * h)
    return G


# ---------------------------------------------------------------------- the fit


def payload_link(desc: RobotDescription, link: str) -> tuple[int, np.ndarray, np.ndarray]:
    """The body index that ``link`` belongs to and ``link``'s pose (R, p) in that body's
    frame; an unknown link, or one fixed to the base (a payload there does not change
    u), is an IdentificationError that names the fix."""
    from ..model.recursive import link_frames

    frames = link_frames(desc)
    names = [lk.name for lk in desc.links]
    if link not in names:
        close = difflib.get_close_matches(link, names, n=3)
        hint = (f"did you mean {' or '.join(repr(c) for c in close)}?" if close else
                f"links are {', '.join(names)}")
        raise IdentificationError(f"--payload {link}: no link named {link!r} in "
                                  f"{desc.name}; {hint}")
    body, R, p = frames[link]
    if body < 0:
        movable = [n for n in names if frames[n][0] >= 0]
        raise IdentificationError(f"--payload {link}: {link!r} is fixed to the base of "
                                  f"{desc.name}, so a payload on it does not change the "
                                  f"joint efforts and cannot be identified; name a link "
                                  f"that a joint moves, e.g. {movable[-1]!r}")
    return body, R, p


def _payload_function(desc: RobotDescription, body: int) -> Any:
    """(N, nq) q, qd, qdd -> (N, nq, 11): the ten regressor columns of body ``body``
    (its frame) and the robot's inverse dynamics (friction and armature included),
    CasADi, no build."""
    import casadi as ca

    from ..model.recursive import RecursiveFormulation, body_regressor

    form = RecursiveFormulation.of(desc)
    nq = desc.nq
    q, qd, qdd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq), ca.SX.sym("qdd", nq)
    Y = body_regressor(form.model, q, qd, qdd)[:, 10 * body:10 * body + 10]
    f = ca.Function("payload", [q, qd, qdd],
                    [ca.densify(ca.horzcat(Y, form.inverse_dynamics(q, qd, qdd)))])
    maps: dict[int, Any] = {}

    def evaluate(qv: np.ndarray, qdv: np.ndarray, qddv: np.ndarray) -> np.ndarray:
        out = np.empty((len(qv), nq, 11))
        for s in range(0, len(qv), BATCH):
            m = min(BATCH, len(qv) - s)
            fm = maps.setdefault(m, f.map(m))
            Y = np.array(fm(qv[s:s + m].T, qdv[s:s + m].T, qddv[s:s + m].T))  # (nq, 11 m)
            out[s:s + m] = Y.reshape(nq, m, 11).transpose(1, 0, 2)
        return out
    return evaluate


def _estimate(lg: Log, cutoff: float | None) -> Samples:
    """:func:`ctcgen.commands.logs.estimate` of ``lg``, by default (no ``cutoff``, a log
    without qd and qdd) at CUTOFF_SCALE times identify's automatic cut-off (at most
    CUTOFF_FRACTION of the rate), with its warnings."""
    if cutoff is not None or (lg.qd is not None and lg.qdd is not None) or lg.n < 3:
        return estimate(lg, cutoff)
    rate = 1.0 / float(np.median(np.diff(lg.t)))
    fc, notes = automatic_cutoff(lg, rate)
    smp = estimate(lg, min(CUTOFF_SCALE * fc, CUTOFF_FRACTION * rate))
    return dataclasses.replace(smp, filter=dataclasses.replace(smp.filter, notes=tuple(notes)))


def payload_rows(smp: Samples, evaluate: Any, T: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The payload's equations of one log: A (n, nq, 10) the filtered regressor columns
    of the payload (link frame: the body's times ``T``), r (n, nq) the filtered effort
    less the robot's filtered inverse dynamics, ``use`` (n, nq) the equations the fit
    uses; n the kept samples (:func:`ctcgen.commands.logs.estimate`)."""
    values = smp.smooth(evaluate(smp.q, smp.qd, smp.qdd))[smp.keep]
    u = smp.smooth(smp.u)[smp.keep]
    return values[..., :10] @ T, u - values[..., 10], smp.used()


def _robot_scales(desc: RobotDescription) -> tuple[float, float]:
    """The robot's mass and length scale (the largest joint offset or link COM distance,
    1 m when there is none)."""
    lengths = [float(np.linalg.norm(j.xyz)) for j in desc.joints]
    lengths += [float(np.linalg.norm(lk.com)) for lk in desc.links]
    return float(sum(lk.mass for lk in desc.links)), max(lengths, default=0.0) or 1.0


def _typical(pi: np.ndarray, robot_mass: float, robot_length: float
             ) -> tuple[np.ndarray, float]:
    """The typical sizes (10,) that the standard errors are judged against, and the
    length L_s: the mass m_s = max(m, MASS_FLOOR robot mass); the first moments
    max(m_s L_s, |h|), L_s = max(LENGTH_SHARE robot length, |h| / m_s); the inertia
    entries max(m_s L_s^2, the largest principal moment of I_o), all of the estimate
    ``pi``: a parameter is determined when it is known to DETERMINED of these."""
    m_s = max(float(pi[0]), MASS_FLOOR * robot_mass, 1e-9)
    h = float(np.linalg.norm(pi[1:4]))
    length = max(LENGTH_SHARE * robot_length, h / m_s)
    _, ixy, _, ixz, iyz, _ = pi[4:]
    Io = np.array([[pi[4], ixy, ixz], [ixy, pi[6], iyz], [ixz, iyz, pi[9]]])
    moment = float(np.max(np.abs(np.linalg.eigvalsh(Io))))
    return (np.array([m_s] + [max(m_s * length, h)] * 3
                     + [max(m_s * length ** 2, moment)] * 6), length)


def identify_payload(robot: RobotDescription | str | os.PathLike[str], link: str,
                     logs: Sequence[Log | str | os.PathLike[str]], *, consistent: bool = True,
                     cutoff: float | None = None, progress: Progress | None = None,
                     topic: str = DEFAULT_TOPIC, time_source: str = "header",
                     max_gap: float | None = None, effort_scale: float = 1.0,
                     logged_effort: Mapping[str, LoggedEffort] | None = None) -> PayloadFit:
    """Identify a payload rigidly attached to ``link`` of ``robot`` from logs, the robot's
    own parameters kept (see the module doc).

    Parameters
    ----------
    robot : RobotDescription or path-like
        The robot's model (as given, or identified: ``ctcgen identify``'s YAML, or a
        URDF with an overlay).
    link : str
        The link the payload is fixed to (a link behind fixed joints, e.g. a tool flange,
        is fine: the payload's parameters are reported in its frame).
    logs : sequence of Log or path-like
        As :func:`ctcgen.commands.identify.identify` takes them (CSV logs or bags).
    consistent : bool
        The physically consistent fit (default); else least squares, projected onto
        physical values where it is not.
    cutoff, progress, topic, time_source, max_gap, effort_scale, logged_effort :
        As :func:`ctcgen.commands.identify.identify`'s.

    Returns
    -------
    PayloadFit

    Raises
    ------
    IdentificationError
        An unknown link (close names suggested), a link fixed to the base, a log that
        determines none of the ten parameters, or the solver fails.
    LogError
        A log cannot be read or filtered, or all of them hold too few samples.
    """
    from ..description.loader import load_description

    start = time.perf_counter()
    progress = progress or Progress(quiet=True)
    desc = robot if isinstance(robot, RobotDescription) else load_description(robot)
    if not logs:
        raise IdentificationError("identify --payload: no logs given; give at least one "
                                  "(--data LOG.csv)")
    body, R, p = payload_link(desc, link)
    notes: list[str] = []
    with progress.stage("read", f"{len(logs)} log{'s' if len(logs) > 1 else ''}"):
        read, reading = read_logs(logs, desc, topic=topic, time=time_source, max_gap=max_gap,
                                  cutoff=cutoff, progress=progress,
                                  effort=EffortConvention(effort_scale, logged_effort or {}))
        for lg in read:
            if lg.joint_names != desc.joint_names:
                raise IdentificationError(f"{lg.path}: a log of the joints "
                                          f"{', '.join(lg.joint_names)}, not of {desc.name}'s")
            notes.extend(check_log(lg, desc))
        samples = [_estimate(lg, cutoff) for lg in read]
        for smp in samples:
            notes += smp.filter.notes
    T = to_body(R, p)
    with progress.stage("regressor", f"the payload's columns of body {body}"):
        evaluate = _payload_function(desc, body)
        rows = [payload_rows(smp, evaluate, T) for smp in samples]
    n = sum(len(r) for _, r, _ in rows)
    if n <= 10:
        last = samples[-1]
        raise LogError(last.path, int(last.lines[-1]),
                       f"{n} samples in all (after the filters' trim), but the payload fit "
                       "needs more than 10, its number of parameters",
                       "log a longer run (a few seconds of motion)")
    robot_mass, robot_length = _robot_scales(desc)
    with progress.stage("fit", f"weighted least squares, {n * desc.nq} equations, 10 "
                               "unknowns"):
        ls = _least_squares(rows, [smp.filter.correlation for smp in samples])
    # the typical sizes from a ridge estimate (the consistent fit's prior, at the floors'
    # scale): directions the log hardly excites are shrunk towards no payload there, so
    # their noise cannot inflate the sizes they are judged against
    floors, _ = _typical(np.zeros(10), robot_mass, robot_length)
    M = ls.R[:, :10] * floors
    ridge = floors * np.linalg.solve(M.T @ M + REGULARISATION * np.eye(10), M.T @ ls.R[:, 10])
    typical, length = _typical(ridge, robot_mass, robot_length)
    determined = np.asarray(ls.std <= DETERMINED * typical)
    if not np.any(determined):
        last = samples[-1]
        raise IdentificationError(
            f"{last.path}: the log does not excite the payload on {link!r}: none of its 10 "
            f"parameters is determined (standard errors {_list(ls.std, 3)}, against typical "
            f"sizes {_list(typical, 3)}); log a motion of the joints that carry it, with "
            "accelerations and orientations that change (ctcgen excite)")
    solver = ""
    if consistent:
        with progress.stage("consistent", "pseudo-inertia positive semi-definite (cvxpy)"):
            pi, solver = _consistent_fit(ls, typical, length)
    else:
        pi = ls.x.copy()
    pi, moved = project(pi, typical, length)
    if moved > 0 and not consistent:
        notes.append(f"the least-squares payload is not physical (pseudo-inertia "
                     f"eigenvalues {_list(np.linalg.eigvalsh(pseudo_inertia(ls.x)), 3)}): "
                     f"projected onto physical values (scaled distance {moved:.3g}); the "
                     "consistent fit (the default) fits within them")
    for k, name in enumerate(PAYLOAD_PARAMETERS):
        if determined[k]:
            continue
        why = ("not excited at all" if not np.isfinite(ls.std[k]) else
               f"std {ls.std[k]:.3g} is {ls.std[k] / typical[k]:.3g} times its typical "
               f"size {typical[k]:.3g}")
        source = ("what the log leaves free comes from the consistent fit's prior (no "
                  "payload) within the physical set" if consistent else
                  "least squares: mostly noise")
        notes.append(f"payload {name}: not determined by the logs ({why}); its value "
                     f"{pi[k]:.4g} is uncertain ({source}); log a motion that excites it "
                     f"(ctcgen excite)")
    mass, com, inertia = rigid_body(to_body(R, p) @ pi)
    problem = payload_problem(mass, com, inertia)
    if problem is not None:  # the projection's margin keeps pi inside: a bug otherwise
        raise CtcgenError(f"identify --payload: the fitted payload is not a rigid body "
                          f"({problem}); report this as a bug")
    rms_robot = np.sqrt(ls.gram_r / np.maximum(ls.counts, 1))
    result = PayloadFit(
        robot=desc, link=link, body=body, body_link=desc.actuated[body].child, pose=(R, p),
        pi=pi, pi_ls=ls.x, std=ls.std, determined=determined, typical=typical,
        consistent=consistent, solver=solver, rms_robot=rms_robot,
        rms=_rms(ls, pi), sigma=ls.sigma, cond=ls.cond, samples=n,
        logs=tuple(smp.path for smp in samples),
        filters=tuple(smp.filter.text() for smp in samples), notes=tuple(notes),
        reading=tuple(reading), seconds=time.perf_counter() - start, cov=ls.cov)
    for note in notes:
        warnings.warn(note, IdentificationWarning, stacklevel=2)
    return result


@dataclass(frozen=True, eq=False)
class _Fit:
    x: np.ndarray  # (10,) weighted least squares
    std: np.ndarray  # (10,), inf where not excited
    cov: np.ndarray  # (10, 10), s^2 times the sandwich
    sigma: np.ndarray  # (nq,)
    cond: float
    R: np.ndarray  # (11, 11): R of the weighted [A, r] (columns as given)
    counts: np.ndarray  # (nq,) equations per joint
    factors: np.ndarray  # (nq, 11, 11): per joint the R of [A_j, r_j], unweighted
    gram_r: np.ndarray  # (nq,): sum of r_j^2 over the used equations


def _least_squares(rows: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                   correlation: Sequence[float]) -> _Fit:
    """OLS, then WLS with joint j's rows weighted by 1 / sigma_j; the standard errors
    from the sandwich covariance with each log's residual correlation (as
    :func:`ctcgen.commands.identify.identify`'s)."""
    nq = rows[0][1].shape[1]
    per_log = []
    for A, r, use in rows:
        w = use.astype(float)
        per_log.append([np.column_stack([A[:, j, :] * w[:, j, None], r[:, j] * w[:, j]])
                        for j in range(nq)])
    counts = np.sum([use.sum(axis=0) for _, _, use in rows], axis=0)
    factors = np.stack([_qr_r(np.vstack([blocks[j] for blocks in per_log]))
                        for j in range(nq)])
    gram_r = np.sum(factors[:, :, 10] ** 2, axis=1)
    x0 = _solve(factors.reshape(-1, 11))[0]
    v0 = np.append(x0, -1.0)
    dof = np.maximum(counts - 10.0 / nq, 1.0)
    sigma = np.sqrt(np.sum((factors @ v0) ** 2, axis=1) / dof)
    floor = 1e-7 * max(float(np.max(np.sqrt(gram_r / np.maximum(counts, 1)))),
                       np.finfo(float).tiny)
    sigma = np.maximum(sigma, floor)
    weighted = (factors / sigma[:, None, None]).reshape(-1, 11)
    x, scale, Vt, sv, live = _solve(weighted)
    R = _qr_r(weighted)
    s2 = float(np.sum((weighted @ np.append(x, -1.0)) ** 2)) / max(int(counts.sum()) - 10, 1)
    # (A^T A)^+ in the scaled coordinates, over the excited directions
    Vl, sl = Vt[live], sv[live]
    inverse = (Vl.T / sl ** 2) @ Vl
    meat = np.zeros((10, 10))
    for blocks, cor in zip(per_log, correlation):
        for j in range(nq):
            G = blocks[j][:, :10] / (sigma[j] * scale)
            meat += cor * (G.T @ G)
    # inverse meat inverse as H H^T (positive semi-definite also where roundoff is not)
    e, Q = np.linalg.eigh(0.5 * (meat + meat.T))
    H = inverse @ (Q * np.sqrt(np.maximum(e, 0.0))) / scale[:, None]
    cov = s2 * (H @ H.T)
    std = np.sqrt(s2 * np.sum(H ** 2, axis=1))
    null = Vt[~live]
    if len(null):
        share = np.sqrt(np.sum(null ** 2, axis=0))
        std[share > 1e-6] = np.inf
    std[scale == 0] = np.inf
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    return _Fit(x, std, cov, sigma, cond, R, counts, factors, gram_r)


def _qr_r(A: np.ndarray) -> np.ndarray:
    """The (11, 11) R of A's QR (zero rows below when A has fewer rows)."""
    R = np.asarray(np.linalg.qr(A, mode="r"))
    if R.shape[0] < A.shape[1]:
        R = np.vstack([R, np.zeros((A.shape[1] - R.shape[0], A.shape[1]))])
    return R[:A.shape[1]]


def _solve(Ab: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of [A, b] with A's columns scaled to unit norm, by the SVD, the
    minimum-norm solution over the directions the data excite (singular values above
    the largest / MAX_CONDITION). Returns x, the column norms, V^T, the singular values
    and which directions are excited."""
    A, b = Ab[:, :-1], Ab[:, -1]
    scale = np.linalg.norm(A, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    U, sv, Vt = np.linalg.svd(A / scale, full_matrices=False)
    live = sv > sv[0] / MAX_CONDITION if sv[0] > 0 else np.zeros(len(sv), dtype=bool)
    if not np.any(live):
        raise IdentificationError("the logs do not move the payload at all (its regressor "
                                  "columns are zero): log a motion of the joints that "
                                  "carry it")
    coef = np.where(live, (U.T @ b) / np.where(live, sv, 1.0), 0.0)
    return (Vt.T @ coef) / scale, scale, Vt, sv, live


def _scaled_map(typical: np.ndarray, length: float) -> tuple[np.ndarray, float]:
    return np.diag([1.0 / length] * 3 + [1.0]), float(typical[0])


def _consistent_fit(ls: _Fit, typical: np.ndarray, length: float) -> tuple[np.ndarray, str]:
    """min ||R [D x; -1]||^2 + lambda ||x||^2 over x = pi / typical, subject to the
    scaled pseudo-inertia >= MARGIN (cvxpy, Clarabel; SCS when it is missing)."""
    try:
        import cvxpy as cp
    except ImportError:
        raise CtcgenError("the consistent fit needs cvxpy: pip install 'ctcgen[identify]' "
                          "(or identify with --no-consistent)") from None
    x = cp.Variable(10)
    M = ls.R[:, :10] * typical
    objective = cp.norm(cp.hstack([M @ x - ls.R[:, 10], np.sqrt(REGULARISATION) * x]), 2)
    S, m_s = _scaled_map(typical, length)
    E = np.stack([(S @ pseudo_inertia(e * typical) @ S / m_s).ravel(order="F")
                  for e in np.eye(10)], axis=1)
    J = cp.reshape(E @ x, (4, 4), order="F")
    problem = cp.Problem(cp.Minimize(objective), [(J + J.T) / 2 >> MARGIN * np.eye(4)])
    solver = "CLARABEL" if "CLARABEL" in cp.installed_solvers() else "SCS"
    options: dict[str, Any] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-8,
                               "max_iter": 500} if solver == "CLARABEL" else {"eps": 1e-9}
    try:
        with warnings.catch_warnings():  # "may be inaccurate": the status says it, below
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **options)
    except cp.error.SolverError as exc:
        raise IdentificationError(f"the consistent payload fit failed: {solver}: "
                                  f"{exc}") from None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or x.value is None:
        raise IdentificationError(f"the consistent payload fit failed: {solver} ended "
                                  f"{problem.status}; identify with --no-consistent to see "
                                  "the least-squares fit")
    status = problem.status.replace("_", " ")
    return typical * np.asarray(x.value), f"{solver.capitalize()}, {status}"


def project(pi: np.ndarray, typical: np.ndarray, length: float,
            margin: float = MARGIN) -> tuple[np.ndarray, float]:
    """``pi`` with its scaled pseudo-inertia S J S / m_s projected onto {J >= 2 margin}
    where it is below ``margin`` (eigenvalues raised: the nearest such matrix in the
    Frobenius norm); the scaled distance moved (0: unchanged)."""
    S, m_s = _scaled_map(typical, length)
    J = S @ pseudo_inertia(pi) @ S / m_s
    w, V = np.linalg.eigh(0.5 * (J + J.T))
    if w[0] >= margin:
        return pi, 0.0
    Jp = (V * np.maximum(w, 2.0 * margin)) @ V.T
    Si = np.linalg.inv(S)
    return from_pseudo_inertia(Si @ Jp @ Si * m_s), float(np.linalg.norm(Jp - J))


def _rms(ls: _Fit, pi: np.ndarray) -> np.ndarray:
    """Per joint, the RMS of r_j - A_j pi over its used equations (from the factors)."""
    v = np.append(pi, -1.0)
    return np.asarray(np.sqrt(np.sum((ls.factors @ v) ** 2, axis=1)
                              / np.maximum(ls.counts, 1)))


__all__ = ["PAYLOAD_PARAMETERS", "PayloadFit", "from_pseudo_inertia", "identify_payload",
           "payload_link", "payload_rows", "project", "rigid_body", "to_body"]
