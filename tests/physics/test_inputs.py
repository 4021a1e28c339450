"""Bad input to the simulation API gives an InputError naming the value."""

import warnings

import numpy as np
import pytest

import physics


@pytest.mark.parametrize("speed", [0.0, -5.0, float("nan"), float("inf")])
def test_bad_speed(paper_bridge, hs20, speed):
    with pytest.raises(physics.InputError, match="speed"):
        physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), speed)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan")])
def test_bad_dt(paper_bridge, hs20, dt):
    with pytest.raises(physics.InputError, match="dt"):
        physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 20.0, dt=dt)


def test_coarse_dt_warns_and_unstable_dt_refuses(paper_bridge, hs20):
    with pytest.warns(physics.TimeStepWarning, match="steps per period"):
        physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 20.0, dt=4e-3)
    with pytest.raises(physics.InputError, match="stability"):
        physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 20.0, dt=0.05)


def test_default_dt_does_not_warn(paper_bridge, hs20):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 20.0)
    assert not [w for w in caught if issubclass(w.category, physics.TimeStepWarning)]
    assert c.time[1] < 0.1 / paper_bridge.modal.frequencies_hz.max()


def test_bad_lane_and_vehicle(paper_bridge, hs20):
    with pytest.raises(physics.InputError, match="lane"):
        physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 20.0, lane=5)
    from physics.vehicles import vehicle_from_name

    with pytest.raises(physics.InputError, match="unknown vehicle 'tank'"):
        vehicle_from_name("tank")
    with pytest.raises(physics.InputError, match="mass"):
        physics.SprungMass(-1.0, 1e5)


def test_mismatched_batch_lengths(paper_bridge, hs20):
    with pytest.raises(physics.InputError, match="roads has 2 entries for 3 crossings"):
        physics.simulate_batch(
            paper_bridge, hs20, [physics.RoadProfile.flat()] * 2, np.array([10.0, 20.0, 30.0])
        )


def test_displacement_needs_modal_history(paper_bridge, hs20):
    c = physics.simulate(paper_bridge, hs20, physics.RoadProfile.flat(), 20.0)
    with pytest.raises(physics.InputError, match="keep_modal"):
        c.displacement(12.0)


def test_same_seed_same_road_at_every_speed(paper_bridge, hs20):
    # a crossing's road depends on its seed only, not on its speed or batch
    road = physics.RoadProfile.from_class("average", seed=9)
    a, b = physics.simulate_batch(paper_bridge, hs20, road, [15.0, 30.0])
    c = physics.simulate(paper_bridge, hs20, road, 30.0)
    np.testing.assert_array_equal(b.stress, c.stress)
    assert a.s_re != b.s_re
