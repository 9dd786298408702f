"""Size distributions: what a type draws is what its case asks for (Kolmogorov–Smirnov against
CDFs written here from the laws, binomial counts for discrete fractions), every key is checked
with file, key and reason, and ``--set`` reaches a distribution's keys. No Taichi."""
import math

import numpy as np
import pytest
from scipy import integrate, stats

from tdem.case import CaseError, parse_case
from tdem.case.sizes import size_distribution

DRAWS = 4000  # the issue asks for at least 2 000 per continuous kind
KS_P_FLOOR = 0.01
# a discrete share is binomial: its count within this many standard deviations of n p
BINOMIAL_SIGMAS = 4.0


def _uniform_cdf(d, low, high):
    return np.clip((d - low) / (high - low), 0.0, 1.0)


def _truncated(cdf, low, high):
    """The CDF of a law truncated to [low, high]."""
    return lambda d: np.clip((cdf(d) - cdf(low)) / (cdf(high) - cdf(low)), 0.0, 1.0)


def _normal_cdf(mean, sd):
    return lambda d: 0.5 * (1.0 + np.vectorize(math.erf)((np.asarray(d) - mean) / (sd * math.sqrt(2.0))))


def _lognormal_cdf(median, sigma):
    return lambda d: 0.5 * (1.0 + np.vectorize(math.erf)(np.log(np.asarray(d) / median) / (sigma * math.sqrt(2.0))))


CDF_GRID_POINTS = 200_001  # the trapezoid rule's error on it is far below the KS test's 1/sqrt(draws)


def _number_cdf_of_mass_law(mass_pdf, low, high):
    """The CDF by number of a law given by mass: number density ∝ mass density / d³, integrated
    numerically on a fine grid (an independent route from the rejection the code draws with)."""
    grid = np.linspace(low, high, CDF_GRID_POINTS)
    cumulative = integrate.cumulative_trapezoid(mass_pdf(grid) / grid ** 3, grid, initial=0.0)
    return lambda d: np.interp(d, grid, cumulative / cumulative[-1])


CONTINUOUS = [
    ({"distribution": "uniform", "min": 1e-3, "max": 4e-3},
     _truncated(lambda d: _uniform_cdf(d, 1e-3, 4e-3), 1e-3, 4e-3)),
    ({"distribution": "normal", "mean": 2e-3, "sd": 0.5e-3, "min": 1.2e-3, "max": 3.5e-3},
     _truncated(_normal_cdf(2e-3, 0.5e-3), 1.2e-3, 3.5e-3)),
    ({"distribution": "lognormal", "median": 2e-3, "sigma": 0.4, "min": 1e-3, "max": 6e-3},
     _truncated(_lognormal_cdf(2e-3, 0.4), 1e-3, 6e-3)),
    ({"distribution": "uniform", "min": 1e-3, "max": 4e-3, "by": "mass"},
     _number_cdf_of_mass_law(np.ones_like, 1e-3, 4e-3)),
    ({"distribution": "lognormal", "median": 2e-3, "sigma": 0.4, "min": 1e-3, "max": 6e-3, "by": "mass"},
     _number_cdf_of_mass_law(lambda d: stats.lognorm.pdf(d, 0.4, scale=2e-3), 1e-3, 6e-3)),
]


@pytest.mark.parametrize("table, number_cdf", CONTINUOUS,
                         ids=["uniform", "normal", "lognormal", "uniform-by-mass", "lognormal-by-mass"])
def test_a_continuous_distribution_draws_the_law_it_names(table, number_cdf):
    sizes = size_distribution("<test>", "diameter", dict(table))
    drawn = sizes.draw(np.random.default_rng(7), DRAWS)
    assert drawn.min() >= sizes.smallest and drawn.max() <= sizes.largest
    assert stats.kstest(drawn, number_cdf).pvalue > KS_P_FLOOR


def test_the_ks_check_fails_a_draw_of_the_wrong_law():
    """The control: draws by number judged against the law by mass are refused."""
    by_number = size_distribution("<test>", "diameter", {"distribution": "uniform", "min": 1e-3, "max": 4e-3})
    drawn = by_number.draw(np.random.default_rng(7), DRAWS)
    assert stats.kstest(drawn, _number_cdf_of_mass_law(np.ones_like, 1e-3, 4e-3)).pvalue < 1e-6


@pytest.mark.parametrize("by", ["number", "mass"])
def test_discrete_fractions_hold_by_number_and_by_mass(by):
    diameters, fractions = [1e-3, 2e-3, 4e-3], [0.5, 0.3, 0.2]
    sizes = size_distribution("<test>", "diameter", {"distribution": "discrete", "diameters": diameters,
                                                     "fractions": fractions, "by": by})
    drawn = sizes.draw(np.random.default_rng(11), DRAWS)
    counts = np.array([np.count_nonzero(drawn == d) for d in diameters])
    assert counts.sum() == DRAWS
    weights = np.asarray(fractions) / (np.asarray(diameters) ** 3 if by == "mass" else 1.0)
    shares = weights / weights.sum()
    spread = np.sqrt(DRAWS * shares * (1.0 - shares))
    # by mass, a diameter's number share is its mass share / d³ (normalised): 0.925, 0.069, 0.0058
    assert np.all(np.abs(counts - DRAWS * shares) < BINOMIAL_SIGMAS * spread)


def _case(diameter, **simulation):
    return {
        "simulation": {"duration": 0.1, "domain_min": [0.0, 0.0, 0.0], "domain_max": [0.1, 0.1, 0.1], **simulation},
        "material": [{"name": "glass", "youngs_modulus": 1e7, "poisson_ratio": 0.3, "density": 2500.0}],
        "interaction": [{"materials": ["glass", "glass"], "restitution": 0.5, "friction": 0.5}],
        "particle_type": [{"name": "grain", "diameter": diameter, "material": "glass"}],
    }


LOGNORMAL = {"distribution": "lognormal", "median": 0.004, "sigma": 0.3, "min": 0.002, "max": 0.008}


@pytest.mark.parametrize("diameter, key, reason", [
    ({**LOGNORMAL, "min": 0.009}, "diameter.min", "below max"),
    ({"distribution": "discrete", "diameters": [0.002, 0.004], "fractions": [0.5, 0.6]},
     "diameter.fractions", "sum to 1"),
    ({"distribution": "discrete", "diameters": [0.002, 0.004], "fractions": [1.0]}, "diameter.fractions", "entries"),
    ({"distribution": "discrete", "diameters": [0.002, -0.004], "fractions": [0.5, 0.5]},
     "diameter.diameters[1]", "> 0"),
    ({"distribution": "normal", "mean": 0.004, "sd": 0.0001, "min": 0.006, "max": 0.008}, "diameter",
     "tail empty"),
    ({**LOGNORMAL, "sigma": -0.3}, "diameter.sigma", "> 0"),
    ({**LOGNORMAL, "mode": 0.003}, "diameter.mode", "unknown key"),
    ({"distribution": "weibull", "min": 0.002, "max": 0.004}, "diameter.distribution", "must be one of"),
    ({**LOGNORMAL, "by": "volume"}, "diameter.by", "must be one of"),
    ("0.004", "diameter", "must be a number"),
])
def test_a_bad_distribution_is_refused_naming_file_key_and_reason(diameter, key, reason):
    with pytest.raises(CaseError) as error:
        parse_case(_case(diameter), source="sizes.toml")
    message = str(error.value)
    assert message.startswith("sizes.toml: [[particle_type]] #1 ('grain')." + key)
    assert reason in message


def test_set_reaches_a_distributions_keys_and_the_case_resolves_them():
    case = parse_case(_case(dict(LOGNORMAL)), overrides={"particle_type[0].diameter.sigma": 0.5,
                                                       "particle_type.grain.diameter.max": 0.01})
    sizes = case.particle_types[0].sizes
    assert (sizes["sigma"], sizes.largest, sizes.smallest) == (0.5, 0.01, 0.002)
    assert case.resolved["particle_type"][0]["diameter"] == {**LOGNORMAL, "sigma": 0.5, "max": 0.01, "by": "number"}
    with pytest.raises(CaseError, match="diameter is not a table"):
        parse_case(_case(0.004), overrides={"particle_type[0].diameter.sigma": 0.5})


def test_explicit_particles_of_a_distribution_give_their_diameters_within_its_bounds():
    raw = _case(dict(LOGNORMAL))
    raw["particles"] = [{"particle_type": "grain", "positions": [[0.05, 0.05, 0.05]]}]
    with pytest.raises(CaseError, match=r"\.diameters: particle type 'grain' has a size distribution"):
        parse_case(raw, source="sizes.toml")
    raw["particles"][0]["diameters"] = [0.009]
    with pytest.raises(CaseError, match=r"diameters\[0\]: 0.009 m lies outside"):
        parse_case(raw, source="sizes.toml")
    raw["particles"][0]["diameters"] = [0.003]
    assert parse_case(raw).particles[0].diameters == (0.003,)


def test_explicit_particles_overlapping_across_a_periodic_face_are_refused():
    """Two spheres at either end of an x-periodic box overlap through the face (by the minimum
    image): refused, as the same pair in the middle would be; without periodic sides they are apart."""
    raw = _case(0.004, periodic=["x"])
    raw["particles"] = [{"particle_type": "grain", "positions": [[0.0015, 0.05, 0.05], [0.0985, 0.05, 0.05]]}]
    with pytest.raises(CaseError, match=r"positions\[1\]: overlaps .*positions\[0\] by 0.001 m"):
        parse_case(raw, source="sizes.toml")
    raw["simulation"]["periodic"] = []
    assert len(parse_case(raw).particles[0].positions) == 2
