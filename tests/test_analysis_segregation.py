"""Vertical segregation of a layered packing against a mixed one."""
import numpy as np
import pytest

from lattices import simple_cubic
from tdem.analysis.density import vertical_profiles
from tdem.analysis.regions import BoxRegion
from tdem.io.packing import Packing
from tdem.analysis.segregation import lacey_index, mean_vertical_position
from tolerances import ROUND_OFF

D = 0.01  # m


def lattice_with_types(layered: bool):
    """A 12 × 12 × 12 simple cubic block; 'small' are the lower 4 layers (layered) or a random third."""
    pos = simple_cubic(D, (12, 12, 12), origin=(D / 2, D / 2, D / 2))
    if layered:
        small = pos[:, 2] < 4 * D
    else:
        small = np.random.default_rng(0).permutation(len(pos)) < len(pos) // 3
    types = small.astype(int)
    radius = np.where(small, 0.2 * D, 0.5 * D)
    return Packing(pos, radius, types, ("large", "small"), np.array([D, 0.4 * D]))


def test_layered_packing_mean_heights_and_lacey_index():
    packing = lattice_with_types(layered=True)
    z = mean_vertical_position(packing)
    assert z["small"] == pytest.approx(2 * D, rel=ROUND_OFF, abs=0)  # layers at 0.5, 1.5, 2.5, 3.5 d
    assert z["large"] == pytest.approx(8 * D, rel=ROUND_OFF, abs=0)  # layers 4.5 … 11.5 d
    region = BoxRegion((0, 0, 0), (12 * D, 12 * D, 12 * D))
    lacey = lacey_index(packing, region, cell_m=2 * D)
    assert lacey["type"] == "small"
    assert lacey["index"] == pytest.approx(0.0, abs=ROUND_OFF)  # 2.9e-16 measured
    profile = vertical_profiles(packing, region, slab_m=2 * D)
    assert profile["number_fraction"]["small"] == [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]


def test_randomly_mixed_packing_has_lacey_index_near_one():
    packing = lattice_with_types(layered=False)
    region = BoxRegion((0, 0, 0), (12 * D, 12 * D, 12 * D))
    lacey = lacey_index(packing, region, cell_m=2 * D)
    # a random mixture's index scatters from seed to seed: over seeds 0–19 it is 1.001 ± 0.014
    # (σ; 0.964 at the lowest), and this seed's 0.995; 4σ
    assert lacey["index"] == pytest.approx(1.0, abs=0.06)
    z = mean_vertical_position(packing)
    # the types' mean heights differ by 0.17 D (σ over seeds 0–19; 0.40 D at most): 3σ
    assert z["small"] == pytest.approx(z["large"], abs=0.5 * D)
