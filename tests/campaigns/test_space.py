"""Perturbation specs: parsing, the unit-cube mapping, applying a point, refusals."""

import numpy as np
import pytest

from campaigns.space import SpaceError, parse_space
from formation_model import scenario


@pytest.fixture(scope="module")
def base():
    return scenario.load("paper", overrides={"duration": 5.0})


def test_names_bounds_and_apply(base):
    sp = parse_space(["seed", "poses=0.1", "headings=0.2", "K_f=2:4"], base)
    n = base.n_followers
    assert sp.seed and sp.dimension == 3 * n + 1
    assert sp.names[:2] == ["dx_0", "dx_1"] and sp.names[-1] == "K_f"
    b = sp.bounds
    assert np.allclose(b[:2 * n], [-0.1, 0.1]) and np.allclose(b[2 * n:3 * n], [-0.2, 0.2])
    assert np.allclose(b[-1], [2, 4])
    # Unit cube: the centre is the unperturbed pose and the middle of K_f's range.
    centre = sp.from_unit(np.full(sp.dimension, 0.5))
    assert np.allclose(centre[:-1], 0) and centre[-1] == 3.0
    assert np.allclose(sp.to_unit(centre), 0.5)
    point = sp.sample(np.random.default_rng(3))
    sc = sp.apply(base, point, seed=11)
    assert sc.seed == 11 and sc.params["K_f"] == point[-1]
    assert np.allclose(sc.robots[:, 0] - base.robots[:, 0], point[:n])
    assert np.allclose(sc.robots[:, 1] - base.robots[:, 1], point[n:2 * n])
    assert np.allclose(sc.robots[:, 2] - base.robots[:, 2], point[2 * n:3 * n])
    assert np.all(np.abs(point[:2 * n]) <= 0.1)


def test_default_is_seed_only(base):
    sp = parse_space([], base)
    assert sp.seed and sp.dimension == 0


def test_disturbance_points_within_the_eq1_box(base):
    sp = parse_space(["disturbance=3"], base, allow_disturbance=True)
    p = base.params
    # chi sin t + P in [d_min, d_max] for all t  <=>  d_min + |chi| <= P <= d_max - |chi|.
    assert np.allclose(sp.bounds, [p["d_min"] + abs(p["chi"]), p["d_max"] - abs(p["chi"])])
    assert sp.dimension == base.n_followers * 2 * 3
    sc = sp.apply(base, sp.sample(np.random.default_rng(0)))
    assert sc.disturbance_points.shape == (base.n_followers, 2, 3)


@pytest.mark.parametrize("spec,field", [
    ("foo=1:2", "foo"),                 # unknown name
    ("K_f=-1:2", "K_f"),                # K_f > 0
    ("t_s=-0.01:0.01", "t_s"),          # a sampling time > 0
    ("K_f=3:2", "K_f"),                 # empty range
    ("K_f=a:2", "K_f"),                 # not a number
    ("poses=-0.1", "poses"),            # must be > 0
    ("disturbance=3", "disturbance"),   # ensembles do not take it
])
def test_refusals_name_field_value_rule(base, spec, field):
    with pytest.raises(SpaceError) as exc:
        parse_space([spec], base)
    assert exc.value.field == field and exc.value.rule


def test_repeated_and_joint_corner_refused(base):
    with pytest.raises(SpaceError, match="twice"):
        parse_space(["poses=0.1", "poses=0.2"], base)
    # The disturbance chi sin t + rand_amp U reaches chi + rand_amp, which must stay <= d_max = 0.2
    # (eq. 1).  From chi = 0.05, rand_amp = 0.1 each end is valid alone, but the corner
    # chi = 0.1, rand_amp = 0.15 reaches 0.25.
    b = scenario.with_overrides(base, {"chi": 0.05})
    assert b.params["d_max"] == 0.2 and b.params["rand_amp"] == 0.1
    parse_space(["chi=0.05:0.1"], b)
    parse_space(["rand_amp=0.1:0.15"], b)
    with pytest.raises(SpaceError, match="corner"):
        parse_space(["chi=0.05:0.1", "rand_amp=0.1:0.15"], b)
