"""Where the linear aerodynamics of Eqs. (3), (5) are credible: leaving the envelope ends a run as diverged.

:func:`state_violation` and :func:`command_violation` are the checks, written once as plain functions that the
readable and the compiled engine both run; each returns 0 (inside) or the code of the first check that fails, in a
fixed order. :meth:`Envelope.state_message` and :meth:`Envelope.command_message` word a code for a person.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from f18_sim.core.eom import IALPHA, IBETA, IGAMMA, IP, IR, IV, N_STATES

#: the state checks in the order :func:`state_violation` applies them (its codes are 1 + the index)
STATE_CHECKS = ("non-finite", "|alpha - alpha0|", "|beta|", "|gamma|", "max |p, q, r|", "V")
#: the command checks of :func:`command_violation` (codes 1 + the index)
COMMAND_CHECKS = ("non-finite deflection", "non-finite thrust rate", "max |delta|")


@dataclass(frozen=True)
class Envelope:
    """Limits of the credible model; ``V_ratio_range`` is (V_min, V_max) over the trim speed V0."""

    max_abs_dalpha_rad: float = math.radians(30.0)
    max_abs_beta_rad: float = math.radians(30.0)
    max_abs_gamma_rad: float = math.radians(85.0)
    V_ratio_range: tuple[float, float] = (0.3, 2.0)
    max_abs_rate_rad_s: float = 10.0
    max_abs_deflection_rad: float = math.radians(90.0)

    def constants(self, alpha0_rad: float, V0_ft_s: float) -> tuple:
        """The tuple the check functions take: (alpha0, the five limits, V_min, V_max) [rad, rad/s, ft/s]."""
        return (alpha0_rad, self.max_abs_dalpha_rad, self.max_abs_beta_rad, self.max_abs_gamma_rad,
                self.max_abs_rate_rad_s, self.max_abs_deflection_rad, self.V_ratio_range[0] * V0_ft_s,
                self.V_ratio_range[1] * V0_ft_s)

    def state_message(self, code: int, x, alpha0_rad: float, t_s: float) -> str:  # type: ignore[no-untyped-def]
        """The failed check ``code`` of :func:`state_violation` at ``x``, named with its value and limit."""
        if code == 1:
            bad = [i for i in range(N_STATES) if not math.isfinite(x[i])]
            return f"t = {t_s:.4f} s: non-finite state component(s) {bad}"
        if code == 6:
            lo, hi = self.V_ratio_range
            return f"t = {t_s:.4f} s: V = {x[IV]:.2f} ft/s outside ({lo} V0, {hi} V0)"
        value = (abs(x[IALPHA] - alpha0_rad), abs(x[IBETA]), abs(x[IGAMMA]),
                 max(abs(x[IP]), abs(x[IP + 1]), abs(x[IR])))[code - 2]
        limit = (self.max_abs_dalpha_rad, self.max_abs_beta_rad, self.max_abs_gamma_rad,
                 self.max_abs_rate_rad_s)[code - 2]
        return f"t = {t_s:.4f} s: {STATE_CHECKS[code - 1]} = {value:.4g} exceeds the envelope limit {limit:.4g}"

    def command_message(self, code: int, delta, thrust_rate_lbf_s: float, t_s: float) -> str:  # type: ignore[no-untyped-def]
        """The failed check ``code`` of :func:`command_violation`, named with its value."""
        if code == 1:
            return f"t = {t_s:.4f} s: non-finite deflection command {[float(v) for v in delta]}"
        if code == 2:
            return f"t = {t_s:.4f} s: non-finite thrust-rate command {thrust_rate_lbf_s}"
        v = max(abs(float(delta[0])), abs(float(delta[1])), abs(float(delta[2])))
        return f"t = {t_s:.4f} s: max |delta| = {v:.4g} exceeds the envelope limit {self.max_abs_deflection_rad:.4g}"


def state_violation(x, env: tuple) -> int:  # type: ignore[no-untyped-def]
    """0 if the state is finite and inside the envelope ``env`` (:meth:`Envelope.constants`), else the code of the
    first check that fails (1 + its index in :data:`STATE_CHECKS`)."""
    alpha0, max_dalpha, max_beta, max_gamma, max_rate, _max_deflection, V_lo, V_hi = env
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return 1
    if abs(x[IALPHA] - alpha0) > max_dalpha:
        return 2
    if abs(x[IBETA]) > max_beta:
        return 3
    if abs(x[IGAMMA]) > max_gamma:
        return 4
    if max(abs(x[IP]), abs(x[IP + 1]), abs(x[IR])) > max_rate:
        return 5
    if not V_lo < x[IV] < V_hi:
        return 6
    return 0


def command_violation(delta, thrust_rate_lbf_s: float, env: tuple) -> int:  # type: ignore[no-untyped-def]
    """0 if the commands are finite and the deflections inside the envelope, else the code of the first check that
    fails (1 + its index in :data:`COMMAND_CHECKS`)."""
    for i in range(3):
        if not math.isfinite(delta[i]):
            return 1
    if not math.isfinite(thrust_rate_lbf_s):
        return 2
    if max(abs(delta[0]), abs(delta[1]), abs(delta[2])) > env[5]:
        return 3
    return 0
