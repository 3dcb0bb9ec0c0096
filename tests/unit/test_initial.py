"""The initial state (scenario section ``initial``): each key moves its own state by its value in the state's units,
the reference starts at the trim or engaged on the aircraft, zero offsets are the trim run bit for bit, and the
continuous mode refuses an offset."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import plant_stepper, reference_stepper, simulate
from f18_sil.core.errors import F18SilError
from f18_sim.core.eom import INITIAL_KEYS, N_STATES, OFFSET_KEYS, STATE_NAMES, Plant

#: each offset key, the state it moves (STATE_NAMES), its value and that value in the state's unit, written out by
#: hand (not from the declaration's conversion table)
CASES = [("dx_ft", "x_ft", 12.5, 12.5), ("dy_ft", "y_ft", -3.0, -3.0), ("dz_ft", "z_ft", 40.0, 40.0),
         ("dV_ft_s", "V_ft_s", -7.0, -7.0), ("dchi_deg", "chi_rad", 90.0, math.pi / 2),
         ("dgamma_deg", "gamma_rad", -2.0, -math.pi / 90), ("dmu_deg", "mu_rad", 30.0, math.pi / 6),
         ("dalpha_deg", "alpha_rad", 1.0, math.pi / 180), ("dbeta_deg", "beta_rad", -1.5, -math.pi / 120),
         ("dp_deg_s", "p_rad_s", 4.0, math.pi / 45), ("dq_deg_s", "q_rad_s", -6.0, -math.pi / 30),
         ("dr_deg_s", "r_rad_s", 9.0, math.pi / 20), ("dT_lbf", "T_lbf", 250.0, 250.0)]


def test_every_state_has_one_offset_key():
    assert [c[0] for c in CASES] == [k.name for k in OFFSET_KEYS] and len(OFFSET_KEYS) == N_STATES
    assert [c[1] for c in CASES] == list(STATE_NAMES)
    assert [k.name for k in INITIAL_KEYS] == [k.name for k in OFFSET_KEYS] + ["reference"]


@pytest.mark.parametrize("key, state, value, in_state_unit", CASES)
def test_each_key_moves_its_own_state_by_its_value(key, state, value, in_state_unit):
    cfg = sc.load("paper-fc1-turn", [f"initial.{key}={value}"]).config
    trim = Plant(cfg.truth, cfg.plant_options).trim_state()
    want = trim.copy()
    want[STATE_NAMES.index(state)] += in_state_unit
    np.testing.assert_allclose(plant_stepper(cfg, "reference").x, want, rtol=1e-15, atol=1e-12)
    # the planned start: the reference is at the trim point whatever the offset
    np.testing.assert_array_equal(reference_stepper(cfg, "reference").r[9:12], trim[0:3])


def test_zero_offsets_and_an_engaged_reference_at_trim_are_the_trim_run_bit_for_bit():
    base = simulate(sc.load("paper-fc1-turn", ["duration_s=12"]).config)
    zero = [f"initial.{k.name}=0" for k in OFFSET_KEYS] + ["initial.reference=aircraft"]
    other = simulate(sc.load("paper-fc1-turn", ["duration_s=12"] + zero).config)
    for k in ("x", "delta_rad", "X1r_ft", "omega_v_rad_s"):
        np.testing.assert_array_equal(getattr(base, k), getattr(other, k))


def test_an_engaged_reference_starts_on_the_aircraft_as_it_measures_itself():
    """initial.reference = aircraft: X1r(0) is the aircraft's position and the filters rest on its V, chi, gamma;
    with sensors, on the measured ones (the navigated position: the truth plus the GPS error of step 0)."""
    over = ["initial.dx_ft=30", "initial.dz_ft=-50", "initial.dV_ft_s=12", "initial.dchi_deg=5",
            "initial.dgamma_deg=1", "initial.reference=aircraft"]
    cfg = sc.load("paper-fc1-turn", over).config
    x0 = Plant(cfg.truth, cfg.plant_options).initial_state(cfg.initial_offset)
    r = reference_stepper(cfg, "reference").r
    np.testing.assert_array_equal(r[9:12], x0[0:3])
    np.testing.assert_array_equal(r[[0, 3, 6]], x0[3:6])
    np.testing.assert_array_equal(r[[1, 2, 4, 5, 7, 8]], 0.0)  # at rest
    noisy = sc.load("realistic-fc1-turn", over).config
    x0n = Plant(noisy.truth, noisy.plant_options).initial_state(noisy.initial_offset)
    from f18_sil.core.closed_loop import sensor_model

    err = sensor_model(noisy, "reference").errors[0]
    rn = reference_stepper(noisy, "reference").r
    np.testing.assert_allclose(rn[9:12], x0n[0:3] + err[0:3], rtol=0, atol=1e-9)
    vn = x0n[3] * math.cos(x0n[5]) * math.cos(x0n[4]) + err[3]  # the INS velocity, as f18_sim.core.sensors says
    ve = x0n[3] * math.cos(x0n[5]) * math.sin(x0n[4]) + err[4]
    vd = -x0n[3] * math.sin(x0n[5]) + err[5]
    np.testing.assert_allclose(rn[0], math.sqrt(vn ** 2 + ve ** 2 + vd ** 2), rtol=1e-12)
    np.testing.assert_allclose(rn[3], math.atan2(ve, vn), rtol=1e-12)
    assert abs(rn[0] - x0n[3]) > 1e-6  # the INS velocity error is really there


def test_an_initial_tracking_error_is_removed_and_an_engaged_one_never_appears():
    """A 5 ft altitude offset from the planned start: the error starts at 5 ft and the loops remove it (below 0.1
    ft by the maneuver's start at 10 s); engaged on the aircraft, the same offset is no error at all."""
    planned = simulate(sc.load("paper-fc1-turn", ["initial.dz_ft=-5", "duration_s=10"]).config)
    err = np.abs(planned.x[:, 2] - planned.X1r_ft[:, 2])
    assert err[0] == pytest.approx(5.0, abs=1e-9) and err[-1] < 0.1 and not planned.diverged
    engaged = simulate(sc.load("paper-fc1-turn", ["initial.dz_ft=-5", "initial.reference=aircraft",
                                                  "duration_s=10"]).config)
    assert np.max(np.abs(engaged.x[:, 0:3] - engaged.X1r_ft)) < 1e-6


def test_the_continuous_mode_refuses_an_offset_naming_the_section(tmp_path):
    cfg = sc.load("paper-fc1-turn", ["initial.dmu_deg=2", "mode=continuous"]).config
    with pytest.raises(F18SilError, match="initial"):
        simulate(cfg, "continuous")
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "simulate", "paper-fc1-turn", "--mode", "continuous",
                        "--set", "initial.dmu_deg=2", "--no-plots", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and "initial" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not out.exists()  # nothing written


@pytest.mark.parametrize("item, field", [("initial.dmu_deg=120", "initial.dmu_deg"),
                                         ("initial.dV_ft_s=-400", "initial.dV_ft_s"),
                                         ("initial.reference=nose", "initial.reference"),
                                         ("initial.dq=1", "initial.dq")])
def test_a_bad_initial_key_is_refused_naming_it(item, field):
    with pytest.raises(F18SilError, match=field.replace(".", r"\.")):
        sc.load("paper-fc1-turn", [item])
