"""Viscosity laws: registry, inverse in stress, closed forms, errors."""

import numpy as np
import pytest

from moldfiber.io.materials import load_material
from moldfiber.physics.rheology import VISCOSITY_LAWS, cross_wlf_zero_shear, make_viscosity

CROSS = dict(law="cross_wlf", n=0.3, tau_star=1.5e5, D1=2.6e11, D2=323.15, A1=25.0, A2=51.6)
SPECS = {
    "newtonian": dict(law="newtonian", mu=500.0),
    "power_law": dict(law="power_law", m=2.0e4, n=0.4),
    "cross_wlf": CROSS,
}


def test_every_law_has_a_spec_here():
    assert set(SPECS) == set(VISCOSITY_LAWS)


@pytest.mark.parametrize("name", sorted(VISCOSITY_LAWS))
def test_shear_rate_inverts_the_stress(name, rng):
    v = make_viscosity(SPECS[name], temperature=533.15)
    g = 10 ** rng.uniform(-3, 5, 200)
    tau = v.viscosity(g) * g
    np.testing.assert_allclose(v.shear_rate(tau), g, rtol=1e-10)


@pytest.mark.parametrize("name", sorted(VISCOSITY_LAWS))
def test_viscosity_positive_and_shear_thinning(name):
    v = make_viscosity(SPECS[name], temperature=533.15)
    eta = v.viscosity(np.geomspace(1e-2, 1e5, 50))
    assert np.all(eta > 0)
    assert np.all(np.diff(eta) <= 1e-12 * eta[:-1])


def test_cross_wlf_limits():
    v = make_viscosity(CROSS, temperature=533.15)
    eta0 = cross_wlf_zero_shear(533.15, D1=2.6e11, D2=323.15, A1=25.0, A2=51.6)
    assert v.viscosity(1e-6) == pytest.approx(eta0, rel=1e-4)
    # high-shear asymptote: eta -> tau*^(1-n) (eta0)^n ... i.e. power law eta0 (eta0 g/tau*)^(n-1)
    g = 1e8
    assert v.viscosity(g) == pytest.approx(eta0 * (eta0 * g / 1.5e5) ** (0.3 - 1), rel=1e-3)


def test_power_law_closed_form():
    v = make_viscosity(SPECS["power_law"])
    assert v.viscosity(100.0) == pytest.approx(2.0e4 * 100.0 ** (0.4 - 1))


def test_pbt_gf30_has_a_cross_wlf_law_with_a_source():
    mat = load_material("pbt_gf30")
    assert "source" in mat["viscosity"]
    v = make_viscosity(mat["viscosity"], temperature=533.15)
    eta = float(v.viscosity(1000.0))
    assert 50.0 < eta < 500.0  # the range of PBT-GF30 data sheets at 260 C, 1000 1/s


def test_unknown_law_lists_valid_ones():
    with pytest.raises(ValueError, match="cross_wlf.*newtonian.*power_law"):
        make_viscosity({"law": "carreau_yasuda"})


@pytest.mark.parametrize(
    "spec, match",
    [
        (dict(law="newtonian", mu=-1.0), "mu must be positive"),
        (dict(law="newtonian", mu=0.0), "mu must be positive"),
        (dict(law="power_law", m=1e4, n=1.5), "n must be in"),
        (dict(law="power_law", m=1e4), "missing"),
        (dict(law="newtonian", mu=1.0, nu=2.0), "unknown constant"),
        (dict(CROSS, D1=-1.0), "D1 must be positive"),
    ],
)
def test_bad_constants_are_clear_errors(spec, match):
    with pytest.raises(ValueError, match=match):
        make_viscosity(spec, temperature=533.15, source="x.toml")


def test_cross_wlf_needs_temperature():
    with pytest.raises(ValueError, match="temperature"):
        make_viscosity(CROSS)
