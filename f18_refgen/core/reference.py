"""Reference trajectory: third-order command filters of Eq. (44) and the kinematics of Eq. (1) (ERRATA E5).

``(s + lambda)^3 y_r = lambda^3 y*`` for each of V, chi, gamma gives y_r, y_r', y_r'' as states and y_r''' from the
filter equation, so X1r', X1r'', X1r''' follow in closed form from Eq. (1); X1r itself is the integral of X1r'.

Reference state (shape (12,)): ``(V_r, V_r', V_r'', chi_r, chi_r', chi_r'', gamma_r, gamma_r', gamma_r'', x_r, y_r,
z_r)``. Commands are piecewise: constant V* and gamma*, chi* = chi0 + chi_rate (t - t_start) within a segment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from f18_sim.core.config import Key, keyed
from f18_sim.core.errors import ScenarioError, out_of_range

FloatArray = NDArray[np.float64]
N_REF_STATES = 12

#: The reference's scenario keys (section ``reference``), declared once.
REFERENCE_KEYS = tuple(
    Key(f"lambda_{n}_per_s", "number", 0.2, f"pole of the Eq. (44) filter of {n} at -lambda", "1/s", lo=0.0, hi=10.0)
    for n in ("V", "chi", "gamma"))
REFERENCE = keyed(REFERENCE_KEYS)


@dataclass(frozen=True)
class CommandSegment:
    """From ``t_start_s`` on: V* [ft/s], chi* = chi_rad + chi_rate_rad_s (t - t_start_s), gamma* [rad]."""

    t_start_s: float
    V_ft_s: float
    chi_rad: float
    chi_rate_rad_s: float
    gamma_rad: float

    def __post_init__(self) -> None:
        for n in ("t_start_s", "V_ft_s", "chi_rad", "chi_rate_rad_s", "gamma_rad"):
            v = getattr(self, n)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(out_of_range(f"maneuver.segments.{n}", v, "a finite number"))
        if self.V_ft_s <= 0.0:
            raise ScenarioError(out_of_range("maneuver.segments.V_ft_s", self.V_ft_s, "> 0"))
        if abs(self.gamma_rad) >= math.radians(80.0):
            raise ScenarioError(out_of_range("maneuver.segments.gamma_deg", math.degrees(self.gamma_rad),
                                             "(-80, 80) deg: Eq. (2) is singular at |gamma| = 90 deg"))


class CommandProfile:
    """Piecewise commands (V*, chi*, gamma*). Segment boundaries should lie on the integration grid."""

    def __init__(self, segments: Sequence[CommandSegment]) -> None:
        if not segments:
            raise ScenarioError("maneuver.segments is empty; at least one segment starting at t = 0 is needed")
        if segments[0].t_start_s != 0.0:
            raise ScenarioError(out_of_range("maneuver.segments[0].t_start_s", segments[0].t_start_s, "0"))
        for a, b in zip(segments, segments[1:]):
            if not b.t_start_s > a.t_start_s:
                raise ScenarioError(out_of_range("maneuver.segments.t_start_s", b.t_start_s,
                                                 f"strictly increasing (> {a.t_start_s})"))
        self.segments = tuple(segments)
        self._starts = np.array([s.t_start_s for s in self.segments])

    def segment_index(self, t_s: float) -> int:
        """The segment in force at ``t_s`` (right-continuous; :func:`segment_at`)."""
        return segment_at(t_s, self._starts)

    def value(self, t_s: float, segment: int | None = None) -> tuple[float, float, float]:
        """(V*, chi*, gamma*) at ``t_s``, evaluated on ``segment`` (default: the one in force at t_s). An integrator
        passes the segment of its step's midpoint, so that a step never straddles a jump."""
        s = self.segments[self.segment_index(t_s) if segment is None else segment]
        return s.V_ft_s, s.chi_rad + s.chi_rate_rad_s * (t_s - s.t_start_s), s.gamma_rad

    @staticmethod
    def paper_turn(V0_ft_s: float, t_start_s: float = 10.0) -> CommandProfile:
        """180 deg climbing turn: (V0, 0, 0) before t_start, (V0 + 50 ft/s, 180 deg, 20 deg) after."""
        return CommandProfile([CommandSegment(0.0, V0_ft_s, 0.0, 0.0, 0.0),
                               CommandSegment(t_start_s, V0_ft_s + 50.0, math.pi, 0.0, math.radians(20.0))])

    @staticmethod
    def paper_helix(V0_ft_s: float, t_start_s: float = 10.0, chi_rate_deg_s: float = 6.0) -> CommandProfile:
        """Helix: (V0, 0, 0) before t_start; V* = V0 + 50, chi* = 6 (t - t_start) deg, gamma* = 20 deg after."""
        return CommandProfile([CommandSegment(0.0, V0_ft_s, 0.0, 0.0, 0.0),
                               CommandSegment(t_start_s, V0_ft_s + 50.0, 0.0, math.radians(chi_rate_deg_s),
                                              math.radians(20.0))])


@dataclass(frozen=True)
class Reference:
    """X1r and its first three derivatives (NED, ft, ft/s, ft/s^2, ft/s^3), and the filtered (V_r, chi_r, gamma_r)."""

    X1r: FloatArray
    X1r_d: FloatArray
    X1r_dd: FloatArray
    X1r_ddd: FloatArray
    V_chi_gamma_r: FloatArray


def reference_derivative(t_s: float, r, seg: int, segs, lam, out) -> None:  # type: ignore[no-untyped-def]
    """d/dt of the reference state into ``out``: the Eq. (44) filters on command segment ``seg`` and Eq. (1).

    ``segs`` rows: (t_start, V*, chi*, chi rate, gamma*) (:meth:`ReferenceGenerator.arrays`); ``lam`` rows:
    (l^3, 3 l^2, 3 l) of (V, chi, gamma), so that y''' = l^3 (u - y) - 3 l^2 y' - 3 l y''."""
    u0 = segs[seg, 1]
    u1 = segs[seg, 2] + segs[seg, 3] * (t_s - segs[seg, 0])
    u2 = segs[seg, 4]
    for i in range(3):
        u = u0 if i == 0 else (u1 if i == 1 else u2)
        y, yd, ydd = r[3 * i], r[3 * i + 1], r[3 * i + 2]
        out[3 * i] = yd
        out[3 * i + 1] = ydd
        out[3 * i + 2] = lam[i, 0] * (u - y) - lam[i, 1] * yd - lam[i, 2] * ydd  # Eq. (44)
    V, chi, gam = r[0], r[3], r[6]
    cg = math.cos(gam)
    out[9] = V * math.cos(chi) * cg  # Eq. (1)
    out[10] = V * math.sin(chi) * cg
    out[11] = -V * math.sin(gam)


def segment_at(t_s: float, seg_starts) -> int:  # type: ignore[no-untyped-def]
    """The command segment in force at ``t_s`` (right-continuous)."""
    seg = 0
    for j in range(seg_starts.shape[0]):
        if t_s >= seg_starts[j]:
            seg = j
    return seg


def reference_step(t_s: float, r, segs, lam, dt: float, work) -> None:  # type: ignore[no-untyped-def]
    """The reference state ``r`` at t_s advanced in place by one RK4 step of ``dt``, on the command segment of the
    step's midpoint (a step never straddles a command jump). ``work``: scratch rows (5, 12) for the stages."""
    seg = segment_at(t_s + 0.5 * dt, segs[:, 0])
    k1, k2, k3, k4, s = work[0], work[1], work[2], work[3], work[4]
    reference_derivative(t_s, r, seg, segs, lam, k1)
    for i in range(12):
        s[i] = r[i] + (0.5 * dt) * k1[i]
    reference_derivative(t_s + 0.5 * dt, s, seg, segs, lam, k2)
    for i in range(12):
        s[i] = r[i] + (0.5 * dt) * k2[i]
    reference_derivative(t_s + 0.5 * dt, s, seg, segs, lam, k3)
    for i in range(12):
        s[i] = r[i] + dt * k3[i]
    reference_derivative(t_s + dt, s, seg, segs, lam, k4)
    for i in range(12):
        r[i] = r[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def reference_outputs(r, out) -> None:  # type: ignore[no-untyped-def]
    """X1r, X1r', X1r'', X1r''' into the rows of ``out`` (4, 3) (ERRATA E5). With X1r' = V e(chi, gamma) (Eq. 1):
    X1r'' = V' e + V e' and X1r''' = V'' e + 2 V' e' + V e'', exact from the filter states (y, y', y'')."""
    V, Vd, Vdd, chi, cd, cdd, gam, gd, gdd = r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]
    sc, cc, sg, cg = math.sin(chi), math.cos(chi), math.sin(gam), math.cos(gam)
    e = (cc * cg, sc * cg, -sg)
    e_c = (-sc * cg, cc * cg, 0.0)  # de/dchi
    e_g = (-cc * sg, -sc * sg, -cg)  # de/dgamma
    e_cc = (-cc * cg, -sc * cg, 0.0)
    e_cg = (sc * sg, -cc * sg, 0.0)
    e_gg = (-cc * cg, -sc * cg, sg)
    for i in range(3):
        e_d = e_c[i] * cd + e_g[i] * gd
        e_dd = (e_cc[i] * (cd * cd) + 2.0 * e_cg[i] * cd * gd + e_gg[i] * (gd * gd) + e_c[i] * cdd
                + e_g[i] * gdd)
        out[0, i] = r[9 + i]
        out[1, i] = V * e[i]
        out[2, i] = Vd * e[i] + V * e_d
        out[3, i] = Vdd * e[i] + 2.0 * Vd * e_d + V * e_dd


#: columns of a reference row (the bag's ``reference`` block): t_s, k, X1r, X1r', X1r'', X1r''', V_r, chi_r, gamma_r
N_ROW_COLUMNS = 17


def reference_rows(r, k0: int, dt: float, segs, lam, rows) -> None:  # type: ignore[no-untyped-def]
    """Rows k0 .. k0 + len(rows) - 1 of the reference into ``rows``, advancing the state ``r`` (at step k0 on
    entry) to the step after the last row."""
    R, work = np.empty((4, 3)), np.empty((5, N_REF_STATES))
    for j in range(rows.shape[0]):
        k = k0 + j
        t = k * dt
        reference_outputs(r, R)
        rows[j, 0] = t
        rows[j, 1] = k
        for a in range(4):
            for i in range(3):
                rows[j, 2 + 3 * a + i] = R[a, i]
        rows[j, 14], rows[j, 15], rows[j, 16] = r[0], r[3], r[6]
        reference_step(t, r, segs, lam, dt, work)


class ReferenceGenerator:
    """Eq. (44) filters with poles at -lambda (paper: 0.2 1/s for each of V, chi, gamma) and Eq. (1)."""

    def __init__(self, profile: CommandProfile, lambdas_per_s: tuple[float, float, float] = (0.2, 0.2, 0.2)
                 ) -> None:
        for key, lam in zip(REFERENCE_KEYS, lambdas_per_s):
            key.check(lam, f"reference.{key.name}", ScenarioError)
        self.profile = profile
        self.lambdas = tuple(float(v) for v in lambdas_per_s)
        self.segs, self.lam = self.arrays()

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """The command segments (t_start, V*, chi*, chi rate, gamma*) and the filter constants (l^3, 3 l^2, 3 l),
        as the step functions take them."""
        segs = np.array([[s.t_start_s, s.V_ft_s, s.chi_rad, s.chi_rate_rad_s, s.gamma_rad]
                         for s in self.profile.segments])
        lam = np.array([[v ** 3, 3.0 * v ** 2, 3.0 * v] for v in self.lambdas])
        return segs, lam

    def initial_state(self, X1_0: Sequence[float], V_chi_gamma_0: Sequence[float] | None = None) -> FloatArray:
        """X1r(0) = X1(0); the filters at rest on the first command, or on ``V_chi_gamma_0`` (V [ft/s], chi, gamma
        [rad]: a reference engaged on the aircraft's)."""
        V, chi, gam = self.profile.value(0.0, 0) if V_chi_gamma_0 is None else V_chi_gamma_0
        return np.array([V, 0.0, 0.0, chi, 0.0, 0.0, gam, 0.0, 0.0, X1_0[0], X1_0[1], X1_0[2]])

    def derivative(self, t_s: float, r: FloatArray, segment: int | None = None) -> FloatArray:
        """d/dt of the reference state (on the segment in force at t_s unless one is given)."""
        out = np.empty(N_REF_STATES)
        seg = self.profile.segment_index(t_s) if segment is None else segment
        reference_derivative(t_s, np.asarray(r, dtype=float), seg, self.segs, self.lam, out)
        return out

    def outputs(self, r: FloatArray) -> Reference:
        """X1r and its first three derivatives (:func:`reference_outputs`)."""
        R = np.empty((4, 3))
        reference_outputs(r, R)
        return Reference(R[0], R[1], R[2], R[3], np.array([r[0], r[3], r[6]], dtype=float))
