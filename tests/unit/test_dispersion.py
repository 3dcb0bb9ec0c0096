"""Campaign files (f18_sil.core.dispersion): the samplers' designs, each dimension's mapping to its scenario key,
run i's keys as a scenario, the exact binomial interval of the summary, and bad files refused naming the field."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from f18_sil.core import scenario as sc
from f18_sil.core.campaign import clopper_pearson
from f18_sil.core.dispersion import load_campaign_file, overrides, run_values, samples, scenario_of_run, set_items
from f18_sil.core.errors import ScenarioError

BASE = {"scenario": "paper-fc1-turn", "set": ["duration_s=12"], "runs": 16, "seed": 3,
        "dispersions": [{"key": "uncertainty.factors", "range": [0.3, 1.7]},
                        {"key": "actuators.lag_s", "range": [0.0, 0.05]},
                        {"key": "rates.command_delay_steps", "range": [0, 2]},
                        {"key": "turbulence.seed", "seed": True}]}


def _file(tmp_path, **change):  # type: ignore[no-untyped-def]
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump({**BASE, **change}))
    return load_campaign_file(str(p))


@pytest.mark.parametrize("sampling", ["monte_carlo", "latin_hypercube", "sobol"])
def test_samples_are_seeded_in_the_unit_cube_and_stratified_as_their_design(tmp_path, sampling):
    cf, _ = _file(tmp_path, sampling=sampling)
    u = samples(cf)
    assert u.shape == (16, 6 + 3) and np.all((u >= 0) & (u < 1))
    np.testing.assert_array_equal(u, samples(cf))  # the same seed, the same design
    strata = np.floor(u * 16).astype(int)
    if sampling == "latin_hypercube":  # one sample in each of the 16 strata of every dimension
        assert all(sorted(strata[:, j]) == list(range(16)) for j in range(u.shape[1]))
    if sampling == "sobol":  # 16 = 2^4 points of a scrambled net: balanced in every dimension's halves and quarters
        assert all(np.bincount(np.floor(u[:, j] * 4).astype(int), minlength=4).tolist() == [4] * 4
                   for j in range(u.shape[1]))
    if sampling == "monte_carlo":  # run i is drawn alone: it does not depend on the number of runs
        cf8, _ = _file(tmp_path, sampling=sampling, runs=8)
        np.testing.assert_array_equal(samples(cf8), u[:8])


def test_run_values_map_each_dimension_to_its_key(tmp_path):
    cf, scen = _file(tmp_path)
    u = np.array([0.0] * 6 + [0.5, 0.999999, 0.3])
    v = run_values(cf, u, 4)
    assert all(v[f"uncertainty.factors[{c}]"] == 0.3 for c in scen.resolved["uncertainty"]["coefficients"])
    assert v["actuators.lag_s"] == 0.025 and v["rates.command_delay_steps"] == 2
    assert v["turbulence.seed"] == run_values(cf, u, 4)["turbulence.seed"] != run_values(cf, u, 5)["turbulence.seed"]
    counts = np.bincount([run_values(cf, np.r_[np.zeros(6), 0.0, x, 0.0], 0)["rates.command_delay_steps"]
                          for x in np.linspace(0, 1, 300, endpoint=False)])
    assert counts.tolist() == [100, 100, 100]  # lo..hi, each integer equally likely
    over = overrides(cf, v)
    assert over["uncertainty.factors"] == [0.3] * 6 and list(over)[0] == "uncertainty.factors"
    # as a scenario: the same design model the keys say, the base's trim; and as --set items, read back exactly
    cfg = scenario_of_run(scen.resolved, scen.config.truth, over).config
    assert cfg.nominal_outer.C_Lalpha == 0.3 * cfg.truth.C_Lalpha and cfg.surface_limits.lag_s == 0.025
    again = sc.load("paper-fc1-turn", ["duration_s=12", *set_items(over)]).config
    assert again.nominal_outer == cfg.nominal_outer and again.rates.command_delay_steps == 2


def test_initial_conditions_disperse_as_keys_and_move_run_is_initial_state(tmp_path):
    """initial.* keys are dimensions like any number key: run i's plant starts at the trim plus its drawn offsets
    (degrees to radians), and the engaged reference (``set``) starts on it."""
    from f18_sil.core.closed_loop import plant_stepper, reference_stepper
    from f18_sim.core.eom import IMU, IQ, IZ, Plant

    cf, scen = _file(tmp_path, set=["duration_s=12", "initial.reference=aircraft"], dispersions=[
        {"key": "initial.dz_ft", "range": [-100.0, 100.0]}, {"key": "initial.dmu_deg", "range": [-10.0, 10.0]},
        {"key": "initial.dq_deg_s", "range": [-4.0, 4.0]}])
    u = samples(cf)
    trim = Plant(scen.config.truth).trim_state()
    for i in (0, 7):
        v = run_values(cf, u[i], i)
        assert v["initial.dz_ft"] == -100.0 + 200.0 * u[i, 0]
        cfg = scenario_of_run(scen.resolved, scen.config.truth, overrides(cf, v)).config
        x0 = plant_stepper(cfg, "reference").x
        assert x0[IZ] == trim[IZ] + v["initial.dz_ft"]
        assert x0[IMU] == pytest.approx(math.radians(v["initial.dmu_deg"]), rel=1e-15)
        assert x0[IQ] == pytest.approx(math.radians(v["initial.dq_deg_s"]), rel=1e-15)
        assert reference_stepper(cfg, "reference").r[11] == x0[IZ]


@pytest.mark.parametrize("change, field", [
    ({"runs": 0}, "campaign file: runs"),
    ({"sampling": "halton"}, "campaign file: sampling"),
    ({"dispersions": [{"key": "params.m_alpha", "range": [0, 1]}]}, "dispersions[0].key"),
    ({"dispersions": [{"key": "actuators.lag_s", "range": [0.0, 2.0]}]}, "dispersions[0].range"),
    ({"dispersions": [{"key": "rates.command_delay_steps", "range": [0, 1.5]}]}, "dispersions[0].range"),
    ({"dispersions": [{"key": "outer.nope", "range": [0, 1]}]}, "dispersions[0].key"),
    ({"dispersions": [{"key": "actuators.lag_s", "seed": True}]}, "dispersions[0].seed"),
    ({"extra": 1}, "unknown key(s) ['extra']"),
])
def test_bad_campaign_files_are_refused_naming_the_field(tmp_path, change, field):
    with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]").replace("(", r"\(")
                       .replace(")", r"\)")):
        _file(tmp_path, **change)


def test_clopper_pearson_against_its_closed_forms():
    # k = 0: the upper limit solves (1 - p)^n = alpha/2; k = n: the lower limit solves p^n = alpha/2
    lo, hi = clopper_pearson(0, 10)
    assert lo == 0.0 and math.isclose(hi, 1 - 0.025 ** (1 / 10), rel_tol=1e-12)
    lo, hi = clopper_pearson(20, 20)
    assert hi == 1.0 and math.isclose(lo, 0.025 ** (1 / 20), rel_tol=1e-12)
    lo, hi = clopper_pearson(50, 100)
    assert lo < 0.5 < hi and math.isclose(lo, 1 - hi, rel_tol=1e-12)  # symmetric about one half


def test_influence_ranks_the_inputs_the_error_depends_on_and_the_figures_are_written(tmp_path):
    """Synthetic runs whose error grows with input c and falls with input a (b and d are noise): the ranking puts
    c and a first (Spearman: monotone, sign ignored), the boundary figure uses them, every figure is a PNG."""
    from f18_sil.campaign_plots import campaign_figures, influence

    rng = np.random.default_rng(0)
    rows = []
    for i in range(200):
        f = {n: float(rng.uniform(0.3, 1.7)) for n in "abcd"}
        e = 2.0 * f["c"] - 1.0 * f["a"] + 0.05 * rng.standard_normal()
        m = {"max_abs_error_ft": [e, e, e], "max_abs_deflection_deg": [1.0, 2.0, 3.0]}
        rows.append({"index": i, "factors": f, "end_state": "COMPLETED" if e < 2.5 else "ABORTED", "metrics": m,
                     "accepted": e < 1.5})
    rank = influence(rows, list("abcd"))
    assert list(rank)[:2] == ["c", "a"] and rank["c"] > 0.7 and rank["b"] < 0.2 and rank["d"] < 0.2
    out = campaign_figures(rows, list("abcd"), tmp_path / "fig", "synthetic")
    assert out["boundary_inputs"] == ["c", "a"]
    for name in ("histograms.png", "inputs.png", "boundary.png"):
        assert (tmp_path / "fig" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
