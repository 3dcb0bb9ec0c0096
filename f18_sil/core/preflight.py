"""Checks of a configuration before anything starts, that need more than one field: the reference's feasibility.

Condition (14) of the paper: the outer law inverts B_s of the design model, so B_s must stay well conditioned along
the whole reference, not only where the run happens to be. :func:`check_reference` evaluates B_s on the design model
at the reference (V_r, chi_r, gamma_r), with the bank of a coordinated turn, alpha0, no sideslip and trim thrust,
every 0.1 s of the reference, and refuses the configuration (ScenarioError, naming the time and the number) where
its condition reaches :data:`f18_outer_ctrl.core.smc.MAX_CONDITION_B_S`. The run itself checks every outer step.
"""

from __future__ import annotations

import math

import numpy as np

from f18_outer_ctrl.core.smc import MAX_CONDITION_B_S, DesignModel
from f18_sil.core.errors import ScenarioError
from f18_sim.core.eom import N_STATES


def check_reference(cfg, every_s: float = 0.1, max_condition: float = MAX_CONDITION_B_S) -> dict:  # type: ignore[no-untyped-def]
    """{"max_condition", "t_s"} along the reference; ScenarioError if condition (14) fails somewhere."""
    from f18_sil.core.closed_loop import reference_stepper

    dt = 1.0 / cfg.rates.plant_hz
    n = int(round(cfg.duration_s * cfg.rates.plant_hz)) + 1
    rows = reference_stepper(cfg, "fast").next_rows(n)
    stride = max(1, int(round(every_s / dt)))
    model = DesignModel(cfg.nominal_outer)
    nom = cfg.nominal_outer
    worst, t_worst = 0.0, 0.0
    x = np.zeros(N_STATES)
    for row in rows[::stride]:
        t, V, chi, gam = row[0], row[14], row[15], row[16]
        Vd = row[5:8]  # X1r' = V e(chi, gamma): the turn rate follows from X1r'' below
        acc = row[8:11]
        # the bank of a coordinated turn: the horizontal acceleration normal to the velocity, over gravity
        horiz = np.array([Vd[0], Vd[1]])
        h = float(np.hypot(*horiz))
        a_normal = (horiz[0] * acc[1] - horiz[1] * acc[0]) / h if h > 0 else 0.0
        mu = math.atan2(a_normal, nom.g0_ft_s2 * math.cos(gam))
        x[:] = 0.0
        x[3], x[4], x[5], x[6], x[7], x[12] = V, chi, gam, mu, nom.alpha0_rad, nom.thrust_trim_lbf
        _, _, B_jerk, _, B_beta = model.terms(x)
        B_s = np.vstack([B_jerk, B_beta])
        if not np.all(np.isfinite(B_s)):
            cond = math.inf
        else:
            cond = float(np.linalg.cond(B_s))
        if not cond < max_condition:
            raise ScenarioError(f"maneuver: condition (14) of the paper fails along the reference at t = {t:.1f} s "
                                f"(V_r = {V:.1f} ft/s, gamma_r = {math.degrees(gam):.1f} deg): cond(B_s) = "
                                f"{cond:.3g} >= {max_condition:g}; the outer law could not be inverted there")
        if cond > worst:
            worst, t_worst = cond, float(t)
    return {"max_condition": worst, "t_s": t_worst}
