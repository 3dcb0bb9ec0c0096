"""The F/A-18 parameter set of the paper's Eqs. (3) and (5), one frozen dataclass per flight condition.

Units are US customary throughout (ft, slug, lb, s, rad). The coefficient names keep the paper's symbols as stems;
their units are:

* force coefficients of Eq. (3): ``C_L0, C_D0, C_Q0`` dimensionless; ``*_alpha, *_beta, *_delta_*`` per rad;
  ``C_LV, C_DV, C_QV`` per (ft/s).
* moment derivatives of Eq. (5): ``l_beta, l_delta_*, m_alpha, m_delta_e, n_beta, n_delta_*`` 1/s^2;
  ``l_p, l_q, l_r, m_q, n_p, n_q, n_r, m_alphadot`` 1/s; ``l_betaalpha`` 1/s^2 per rad;
  ``l_ralpha, n_palpha`` 1/s per rad; ``m_V`` 1/(s ft).

Deflections are perturbations from the trim deflections (``delta_e_trim_rad``); see shared/params/README.md.
``Q`` is the side force with the sign that Eq. (2) implies, Q = -Y_wind (ERRATA E4).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from f18_sim.core.errors import ParameterError, out_of_range
from f18_sim.core.files import read_text_capped

#: m_alpha readings of the public model (shared/params/README.md): ``model`` is the model as implemented (its
#: ``Cma`` polynomial used as Cm(alpha): unstable in pitch); ``source_data`` reads ``Cma`` as dCm/dalpha (stable).
M_ALPHA_CHOICES = ("model", "source_data")

#: Aerodynamic coefficients of the design model's forces (Eq. 3) that an uncertainty factor may scale.
FORCE_COEFFICIENTS = ("C_L0", "C_Lalpha", "C_LV", "C_D0", "C_Dalpha", "C_DV", "C_Q0", "C_Qbeta", "C_QV")
#: Control-surface force coefficients: in the simulated plant only (the design neglects them).
SURFACE_FORCE_COEFFICIENTS = ("C_Ldelta_e", "C_Qdelta_r", "C_Ddelta_e", "C_Qdelta_a")
#: Moment derivatives of f_omega in Eq. (5).
MOMENT_DERIVATIVES = ("l_beta", "l_q", "l_r", "l_betaalpha", "l_ralpha", "l_p", "m_alpha", "m_q", "m_V",
                      "m_alphadot", "n_beta", "n_r", "n_p", "n_palpha", "n_q")
#: Control derivatives of B_omega in Eq. (5).
CONTROL_DERIVATIVES = ("l_delta_a", "l_delta_r", "m_delta_e", "n_delta_a", "n_delta_r")
AERO_COEFFICIENTS = FORCE_COEFFICIENTS + SURFACE_FORCE_COEFFICIENTS + MOMENT_DERIVATIVES + CONTROL_DERIVATIVES


def _finite(v: int | float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond any float
        return False


@dataclass(frozen=True)
class F18Params:
    """Every number of the paper's model (Eqs. 1-5) at one trim condition. Validated on construction."""

    name: str
    # flight condition and atmosphere (density held at its trim value, as the (V/V0)^2 scaling of Eq. 5 implies)
    H_ft: float
    mach: float
    rho_slug_ft3: float
    V0_ft_s: float
    g0_ft_s2: float
    # geometry and mass
    S_ft2: float
    b_ft: float
    cbar_ft: float
    mass_slug: float
    # inertia ratios of Eq. (5): i1 = (Iz-Iy)/Ix, i2 = (Iz-Ix)/Iy, i3 = (Iy-Ix)/Iz
    i1: float
    i2: float
    i3: float
    # trim
    alpha0_rad: float
    theta0_rad: float
    delta_e_trim_rad: float
    thrust_trim_lbf: float
    # force coefficients, Eq. (3)
    C_L0: float
    C_Lalpha: float
    C_LV: float
    C_Ldelta_e: float
    C_D0: float
    C_Dalpha: float
    C_DV: float
    C_Q0: float
    C_Qbeta: float
    C_QV: float
    C_Qdelta_r: float
    # moment derivatives, Eq. (5)
    l_beta: float
    l_q: float
    l_r: float
    l_betaalpha: float
    l_ralpha: float
    l_p: float
    m_alpha: float
    m_q: float
    m_V: float
    m_alphadot: float
    n_beta: float
    n_r: float
    n_p: float
    n_palpha: float
    n_q: float
    l_delta_a: float
    l_delta_r: float
    m_delta_e: float
    n_delta_a: float
    n_delta_r: float
    # surface forces of the public model that the paper's Eq. (3) omits (used only if a scenario asks for them)
    C_Ddelta_e: float = 0.0
    C_Qdelta_a: float = 0.0
    m_alpha_choice: str = "model"
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type == "float":
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not _finite(v):
                    raise ParameterError(out_of_range(f"{self.name}.{f.name}", v, "a finite number"))
        positive = ("rho_slug_ft3", "V0_ft_s", "g0_ft_s2", "S_ft2", "b_ft", "cbar_ft", "mass_slug")
        for n in positive:
            if getattr(self, n) <= 0.0:
                raise ParameterError(out_of_range(f"{self.name}.{n}", getattr(self, n), "> 0"))
        if not 0.0 < self.mach < 1.0:
            raise ParameterError(out_of_range(f"{self.name}.mach", self.mach, "(0, 1): subsonic model"))
        if abs(self.alpha0_rad) >= 0.5:
            raise ParameterError(out_of_range(f"{self.name}.alpha0_rad", self.alpha0_rad,
                                              "|alpha0| < 0.5 rad (the linear aerodynamics of Eq. 3)"))
        if self.m_alpha_choice not in M_ALPHA_CHOICES:
            raise ParameterError(out_of_range(f"{self.name}.m_alpha_choice", self.m_alpha_choice,
                                              f"one of {M_ALPHA_CHOICES}"))
        if self.m_delta_e == 0.0:
            raise ParameterError(out_of_range(f"{self.name}.m_delta_e", 0.0, "nonzero (B_omega invertible)"))
        lat_det = self.l_delta_a * self.n_delta_r - self.l_delta_r * self.n_delta_a
        if abs(lat_det) < 1e-9 * max(1.0, abs(self.l_delta_a * self.n_delta_r)):
            raise ParameterError(out_of_range(f"{self.name}.(l_delta_a n_delta_r - l_delta_r n_delta_a)",
                                              lat_det, "nonzero (B_omega invertible)"))

    @property
    def qbar0_lbf_ft2(self) -> float:
        """Dynamic pressure at trim."""
        return 0.5 * self.rho_slug_ft3 * self.V0_ft_s ** 2

    def scaled(self, factor: float, names: tuple[str, ...] | list[str], name_suffix: str = "") -> F18Params:
        """A copy with each coefficient in ``names`` multiplied by ``factor`` (the design model of ERRATA E10)."""
        return self.scaled_each({n: factor for n in names}, name_suffix or f"*{factor:g}")

    def scaled_each(self, factors: dict[str, float], name_suffix: str = "*mc") -> F18Params:
        """A copy with each coefficient ``n`` of ``factors`` multiplied by ``factors[n]`` (a Monte-Carlo draw)."""
        for n, f in factors.items():
            if not math.isfinite(f) or f <= 0.0:
                raise ParameterError(out_of_range(f"uncertainty factor of {n}", f, "a finite number > 0"))
        unknown = sorted(set(factors) - set(AERO_COEFFICIENTS))
        if unknown:
            raise ParameterError(out_of_range("scaled coefficients", unknown, f"names from {AERO_COEFFICIENTS}"))
        changes: dict[str, Any] = {n: f * getattr(self, n) for n, f in factors.items()}
        changes["name"] = self.name + name_suffix
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


FIELD_NAMES = tuple(f.name for f in dataclasses.fields(F18Params))
REQUIRED_FIELDS = tuple(f.name for f in dataclasses.fields(F18Params)
                        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)


def from_mapping(values: dict[str, Any], name: str | None = None) -> F18Params:
    """Build a parameter set from a flat mapping of field names (a user's own table). Unknown keys are refused."""
    unknown = sorted(set(values) - set(FIELD_NAMES))
    if unknown:
        raise ParameterError(f"unknown parameter field(s) {unknown}; allowed: {list(FIELD_NAMES)}")
    vals = dict(values)
    if name is not None:
        vals["name"] = name
    missing = [n for n in REQUIRED_FIELDS if n not in vals]
    if missing:
        raise ParameterError(f"parameter set {vals.get('name', '?')!r} lacks required field(s) {missing}")
    if not isinstance(vals.get("name"), str) or not isinstance(vals.get("source", ""), str):
        raise ParameterError(out_of_range("parameter set name", vals.get("name"), "a string"))
    try:
        return F18Params(**vals)
    except (TypeError, OverflowError) as exc:
        raise ParameterError(f"parameter set {vals['name']!r}: {str(exc)[:200]}") from None


def _from_shared_json(fc: dict[str, Any], name: str, m_alpha: str, source: str) -> F18Params:
    """Map one flight-condition block of the shared f18_params.json layout to the dataclass."""
    if m_alpha not in M_ALPHA_CHOICES:
        raise ParameterError(out_of_range("m_alpha", m_alpha, f"one of {M_ALPHA_CHOICES}"))
    f = fc["force_coefficients"]
    d = fc["moment_derivatives_dimensional"]
    t = fc["trim"]
    g = fc["geometry_mass"]
    c = fc["flight_condition"]
    ir = fc["inertia_ratios"]
    vals: dict[str, Any] = {
        "name": name, "H_ft": c["H_ft"], "mach": c["Mach"], "rho_slug_ft3": c["rho_slug_ft3"],
        "V0_ft_s": c["V0_ft_s"], "g0_ft_s2": c["g0_ft_s2"], "S_ft2": g["S_ft2"], "b_ft": g["b_ft"],
        "cbar_ft": g["cbar_ft"], "mass_slug": g["mass_slug"], "i1": ir["i1"], "i2": ir["i2"], "i3": ir["i3"],
        "alpha0_rad": t["alpha0_rad"], "theta0_rad": t["theta0_rad"], "delta_e_trim_rad": t["delta_e_trim_rad"],
        "thrust_trim_lbf": t["thrust_trim_lb"],
        "C_Ddelta_e": f.get("C_Ddelta_e_extra", 0.0), "C_Qdelta_a": f.get("C_Qdelta_a_extra", 0.0),
        "m_alpha_choice": m_alpha, "source": source,
    }
    for n in ("C_L0", "C_Lalpha", "C_LV", "C_Ldelta_e", "C_D0", "C_Dalpha", "C_DV", "C_Q0", "C_Qbeta", "C_QV",
              "C_Qdelta_r"):
        vals[n] = f[n]
    for n in MOMENT_DERIVATIVES + CONTROL_DERIVATIVES:
        vals[n] = d[n]
    if m_alpha == "source_data":
        vals["m_alpha"] = fc["alternatives"]["m_alpha_if_Cma_polynomial_read_as_dCm_dalpha"]
    return F18Params(**vals)


MAX_PARAMS_FILE_BYTES = 4 << 20  # the shipped table is 20 kB


def bundled_params_path() -> Path:
    """The parameter file shipped with the package (a copy of shared/params/f18_params.json)."""
    return Path(str(resources.files("f18_sim") / "data" / "f18_params.json"))


def load_params(path: str | Path | None = None, condition: str = "FC1", m_alpha: str = "model") -> F18Params:
    """Load one flight condition.

    ``path`` is either the shared layout (top-level keys ``FC1``, ``FC2``, ... with grouped coefficients, as
    ``derive_params.py`` writes it) or a user's flat table: a JSON or YAML mapping of condition name to a flat
    mapping of :class:`F18Params` field names. ``None`` means the bundled file.
    """
    p = Path(path) if path is not None else bundled_params_path()
    text = read_text_capped(p, "params.file", MAX_PARAMS_FILE_BYTES, ParameterError)
    try:
        if p.suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except Exception as exc:  # noqa: BLE001 - any parser failure (syntax, nesting too deep) is the file's fault
        raise ParameterError(f"params.file = {str(p)!r} is not valid JSON/YAML: {str(exc)[:300]}") from None
    if not isinstance(data, dict) or condition not in data or not isinstance(data[condition], dict):
        conds = sorted(k for k, v in data.items() if isinstance(v, dict)) if isinstance(data, dict) else []
        raise ParameterError(out_of_range("params.condition", condition, f"one of {conds} in {p}"))
    block = data[condition]
    if "force_coefficients" in block:
        try:
            return _from_shared_json(block, condition, m_alpha, f"{p.name}:{condition}")
        except (KeyError, TypeError, AttributeError) as exc:
            raise ParameterError(f"params.file = {str(p)!r}: condition {condition!r} lacks or misshapes "
                                 f"{str(exc)[:200]} (the layout of shared/params/f18_params.json)") from None
    vals = dict(block)
    if m_alpha != "model" and "m_alpha_" + m_alpha in vals:
        vals["m_alpha"] = vals.pop("m_alpha_" + m_alpha)
    vals = {k: v for k, v in vals.items() if not k.startswith("m_alpha_")}
    vals.setdefault("source", f"{p.name}:{condition}")
    vals.setdefault("m_alpha_choice", m_alpha)
    try:
        return from_mapping(vals, name=condition)
    except ParameterError as exc:
        raise ParameterError(f"params.file = {str(p)!r}: {exc}") from None
