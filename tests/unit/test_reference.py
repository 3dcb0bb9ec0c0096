"""Reference generator: Eq. (44) step response in closed form; X1r derivatives against finite differences."""

import math

import numpy as np
import pytest

from f18_refgen.core.reference import CommandProfile, CommandSegment, ReferenceGenerator
from f18_refgen.core.stepper import ReferenceStepper
from f18_sil.core.errors import ScenarioError


def run(gen, t_end, dt=1e-3):
    st = ReferenceStepper(gen, dt, [0.0, 0.0, -30000.0])
    out = [st.r.copy()]
    for _ in range(int(round(t_end / dt))):
        st.next_rows(1)
        out.append(st.r.copy())
    return np.array(out)


def test_filter_step_response_closed_form():
    """(s+l)^3 y = l^3 u, step of size A at t0: y = A (1 - e^{-l tau} (1 + l tau + (l tau)^2 / 2)); tol 1e-9."""
    V0, lam, t0 = 700.0, 0.2, 10.0
    gen = ReferenceGenerator(CommandProfile.paper_turn(V0, t0), (lam, lam, lam))
    traj = run(gen, 40.0)
    t = np.arange(len(traj)) * 1e-3
    tau = np.clip(t - t0, 0.0, None)
    shape = 1 - np.exp(-lam * tau) * (1 + lam * tau + (lam * tau) ** 2 / 2)
    np.testing.assert_allclose(traj[:, 0], V0 + 50.0 * shape, atol=1e-9)
    np.testing.assert_allclose(traj[:, 3], math.pi * shape, atol=1e-11)
    np.testing.assert_allclose(traj[:, 6], math.radians(20.0) * shape, atol=1e-11)


@pytest.mark.parametrize("profile", ["turn", "helix"])
def test_reference_derivatives_match_finite_differences(profile):
    V0 = 700.0
    prof = CommandProfile.paper_turn(V0) if profile == "turn" else CommandProfile.paper_helix(V0)
    gen = ReferenceGenerator(prof)
    dt = 1e-3
    traj = run(gen, 30.0, dt)
    for k in (12000, 18000, 25000):
        outs = [gen.outputs(traj[k + j]) for j in (-1, 0, 1)]
        X, Xd, Xdd, Xddd = outs[1].X1r, outs[1].X1r_d, outs[1].X1r_dd, outs[1].X1r_ddd
        # a central difference errs by dt^2/6 |X^(n+2)| = 1.7e-7 |X^(n+2)|, about 3e-6 here (|X^(n+2)| < 20 in
        # these units); 1e-5 absolute is above that and far below the signals (|X'''| ~ 1e-2 .. 1e1)
        np.testing.assert_allclose((outs[2].X1r - outs[0].X1r) / (2 * dt), Xd, atol=1e-5)
        np.testing.assert_allclose((outs[2].X1r_d - outs[0].X1r_d) / (2 * dt), Xdd, atol=1e-5)
        np.testing.assert_allclose((outs[2].X1r_dd - outs[0].X1r_dd) / (2 * dt), Xddd, atol=1e-5)
        assert np.max(np.abs(Xddd)) > 1e-2 and X.shape == (3,)


def test_bad_profiles():
    with pytest.raises(ScenarioError, match="t_start_s"):
        CommandProfile([CommandSegment(1.0, 700.0, 0.0, 0.0, 0.0)])
    with pytest.raises(ScenarioError, match="gamma"):
        CommandSegment(0.0, 700.0, 0.0, 0.0, math.radians(89.0))
    with pytest.raises(ScenarioError, match="lambda"):
        ReferenceGenerator(CommandProfile.paper_turn(700.0), (0.2, -0.2, 0.2))


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_the_loops_reference_series_is_the_reference_nodes_rows(engine):
    """f18_sil.core.loop.reference_series (what the multirate loop reads) against the reference node's rows
    (ReferenceStepper.next_rows): bit for bit, X1r and (V_r, chi_r, gamma_r) at every plant step and X1r ..
    X1r''' at every outer step, over a helix whose commands jump at 0.25 s and a run that does not end on an outer
    step."""
    from f18_sil.core.closed_loop import jit_of
    from f18_sil.core.loop import ReferenceSeries, reference_series
    from f18_sil.core.schedule import Schedule

    sched = Schedule(dt_s=1e-3, n_inner=2, n_outer=20, delay=0, n_steps=1013)
    gen = ReferenceGenerator(CommandProfile.paper_helix(700.0, t_start_s=0.25), (0.5, 0.3, 0.2))
    rows = ReferenceStepper(gen, sched.dt_s, [10.0, -20.0, -30000.0]).next_rows(sched.n_steps + 1)
    st = ReferenceStepper(gen, sched.dt_s, [10.0, -20.0, -30000.0])
    out = ReferenceSeries.empty(sched)
    jit_of(engine)(reference_series)(st.r, gen.segs, gen.lam, sched, *out)
    assert out.outer_R.shape == (51, 4, 3)
    np.testing.assert_array_equal(out.X1r_ft, rows[:, 2:5])
    np.testing.assert_array_equal(out.V_chi_gamma_r, rows[:, 14:17])
    np.testing.assert_array_equal(out.outer_R, rows[::sched.n_outer, 2:14].reshape(-1, 4, 3))
    assert abs(out.V_chi_gamma_r[-1, 0] - 700.0) > 1e-3  # the jump is inside the run
