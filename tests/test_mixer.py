import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fc.control.mixer import PER_ROTOR, PRIORITISED, mix
from fc.model.allocation import rotor_wrench
from fc.model.vehicle import VehicleParams

V = VehicleParams()
VP = V.as_array()
W_MAX = V.rotor_max


def _wrench_of(w):
    return np.array(rotor_wrench(w, VP)[:4])


@given(st.lists(st.floats(0.0, W_MAX), min_size=4, max_size=4))
def test_mixer_inverts_the_allocation_inside_the_limits(speeds):
    w = np.array(speeds)
    for policy in (PRIORITISED, PER_ROTOR):
        # compare w^2 (what the allocation is linear in): sqrt amplifies rounding near 0
        np.testing.assert_allclose(mix(_wrench_of(w), VP, policy) ** 2, w**2, atol=1e-6 * W_MAX**2)


@given(
    st.floats(-20, 40),
    st.floats(-10, 10),
    st.floats(-10, 10),
    st.floats(-5, 5),
    st.sampled_from([PRIORITISED, PER_ROTOR]),
)
def test_mixer_output_is_always_within_rotor_limits(t, tx, ty, tz, policy):
    w = mix(np.array([t, tx, ty, tz]), VP, policy)
    assert np.all(w >= 0.0) and np.all(w <= W_MAX)


def test_saturated_yaw_keeps_thrust_and_roll_when_prioritised():
    hover = V.m * V.g
    demand = np.array([hover, 0.2, 0.0, 8.0])  # 8 N m of yaw: the paper's 60 deg yaw step
    got = _wrench_of(mix(demand, VP, PRIORITISED))
    assert math.isclose(got[0], hover, rel_tol=1e-9)
    assert math.isclose(got[1], 0.2, rel_tol=1e-6)
    assert 0.0 < got[3] < 8.0  # yaw scaled into what was left, same sign


def test_saturated_yaw_steals_thrust_when_clipped_per_rotor():
    hover = V.m * V.g
    got = _wrench_of(mix(np.array([hover, 0.0, 0.0, 8.0]), VP, PER_ROTOR))
    assert got[0] > 1.2 * hover  # two rotors at the limit, two at zero: thrust is no longer the demand


def test_saturated_roll_keeps_thrust_and_direction_when_prioritised():
    hover = V.m * V.g
    got = _wrench_of(mix(np.array([hover, 6.0, 2.0, 0.0]), VP, PRIORITISED))  # 45 deg step demand
    assert math.isclose(got[0], hover, rel_tol=1e-9)
    assert math.isclose(got[1] / got[2], 3.0, rel_tol=1e-9)  # direction of roll/pitch kept
    assert got[1] > 0.5  # as much roll as the rotors give at this thrust


def test_thrust_is_lowered_not_raised_to_keep_roll_authority_at_full_thrust():
    t_max = 4 * V.kf * W_MAX**2
    got = _wrench_of(mix(np.array([2 * t_max, 0.3, 0.0, 0.0]), VP, PRIORITISED))  # a flip asks for 2x max
    assert math.isclose(got[1], 0.3, rel_tol=1e-9)  # roll kept in full
    assert 0.8 * t_max < got[0] < t_max  # thrust lowered just enough
    low = _wrench_of(mix(np.array([0.5, 1.0, 0.0, 0.0]), VP, PRIORITISED))  # near-zero thrust
    assert math.isclose(low[0], 0.5, rel_tol=1e-9) and low[1] < 1.0  # never raised to make room
