"""Parameters: the project's derivation reproduces the shared JSON; bad sets are refused naming the field."""

import dataclasses
import json

import pytest
import yaml

from f18_sil.core.errors import ParameterError
from f18_sim.core.derivation import derive_params, isa_1976
from f18_sim.core.params import F18Params, bundled_params_path, load_params

CONDITIONS = {"FC1": (30000.0, 0.7), "FC2": (25000.0, 0.8)}


@pytest.mark.parametrize("condition", ["FC1", "FC2"])
@pytest.mark.parametrize("m_alpha", ["model", "source_data"])
def test_derivation_reproduces_json_to_1e6(condition, m_alpha):
    """Analytic derivatives here vs the finite differences of shared/params/derive_params.py: 1e-6 relative."""
    ref = load_params(condition=condition, m_alpha=m_alpha)
    got = derive_params(*CONDITIONS[condition], m_alpha=m_alpha)
    for f in dataclasses.fields(F18Params):
        a, b = getattr(ref, f.name), getattr(got, f.name)
        if isinstance(a, float):
            assert b == pytest.approx(a, rel=1e-6, abs=1e-12), f.name


def test_bundled_file_is_the_shared_one():
    shared = bundled_params_path().parents[2].parent / "shared" / "params" / "f18_params.json"
    if not shared.exists():
        pytest.skip("shared/ not beside the checkout")
    assert json.loads(shared.read_text()) == json.loads(bundled_params_path().read_text())


def test_paper_fc1_speed():
    assert load_params(condition="FC1").V0_ft_s == pytest.approx(696.39, abs=0.01)  # the paper prints 696.39 ft/s
    assert isa_1976(0.0).rho_slug_ft3 == pytest.approx(0.0023769, rel=1e-4)  # sea-level ISA density


def test_m_alpha_choices_differ_by_name():
    assert load_params(condition="FC1", m_alpha="model").m_alpha == pytest.approx(2.00717527, rel=1e-8)
    assert load_params(condition="FC1", m_alpha="source_data").m_alpha == pytest.approx(-0.34804640, rel=1e-7)
    with pytest.raises(ParameterError, match="m_alpha"):
        load_params(condition="FC1", m_alpha="stable")


def test_user_table_drops_in(tmp_path, fc1):
    """A user's own flat table (e.g. the paper's Ref. 39) loads by condition name and reruns everything."""
    table = dataclasses.asdict(fc1)
    table["l_delta_a"] = 25.0
    del table["name"]
    path = tmp_path / "ref39.yaml"
    path.write_text(yaml.safe_dump({"MY_FC": table}))
    p = load_params(path, "MY_FC")
    assert p.l_delta_a == 25.0 and p.name == "MY_FC"


@pytest.mark.parametrize("field,value,match", [("mass_slug", -1.0, "mass_slug"), ("mach", 1.2, "mach"),
                                               ("V0_ft_s", float("nan"), "V0_ft_s"),
                                               ("m_delta_e", 0.0, "m_delta_e")])
def test_bad_parameters_name_the_field(fc1, field, value, match):
    with pytest.raises(ParameterError, match=match):
        dataclasses.replace(fc1, **{field: value})


def test_unknown_field_in_user_table(tmp_path, fc1):
    table = dataclasses.asdict(fc1)
    table["C_Lbeta"] = 1.0
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump({"X": table}))
    with pytest.raises(ParameterError, match="C_Lbeta"):
        load_params(path, "X")
    with pytest.raises(ParameterError, match="params.condition"):
        load_params(path, "FC9")


def test_scaled_design_model(fc1):
    nom = fc1.scaled(0.3, ["C_Lalpha"])
    assert nom.C_Lalpha == pytest.approx(0.3 * fc1.C_Lalpha) and nom.C_L0 == fc1.C_L0
    with pytest.raises(ParameterError, match="scaled coefficients"):
        fc1.scaled(0.3, ["C_Lfoo"])
