import numpy as np
import pytest

from leglab.core import gaits
from leglab.robots import get_robot

LEGS = get_robot("quadruped").legs


def contact_pattern(name: str, n: int = 200) -> np.ndarray:
    g = gaits.get_gait(name)
    clock = np.linspace(0, 1, n, endpoint=False, dtype=np.float32)
    phase = gaits.leg_phases(clock, np.tile(np.array(g.offsets, np.float32), (n, 1)))
    return gaits.desired_contact(phase, np.full(n, g.duty))


def together(pattern: np.ndarray, a: str, b: str) -> bool:
    return bool(np.all(pattern[:, LEGS.index(a)] == pattern[:, LEGS.index(b)]))


def test_trot_pairs_diagonals():
    p = contact_pattern("trot")
    assert together(p, "FL", "RR") and together(p, "FR", "RL")
    assert not together(p, "FL", "FR")


def test_pace_pairs_sides():
    p = contact_pattern("pace")
    assert together(p, "FL", "RL") and together(p, "FR", "RR")
    assert not together(p, "FL", "FR")


def test_bound_pairs_front_and_back():
    p = contact_pattern("bound")
    assert together(p, "FL", "FR") and together(p, "RL", "RR")
    assert not together(p, "FL", "RL")


def test_pronk_moves_all_feet_together():
    p = contact_pattern("pronk")
    assert all(together(p, "FL", leg) for leg in LEGS)
    assert (~p).any(), "pronk must have a flight phase"


def test_step_lifts_one_foot_at_a_time():
    p = contact_pattern("step")
    assert np.all((~p).sum(1) <= 1)
    assert all((~p[:, i]).any() for i in range(4))


def test_stand_never_lifts():
    assert contact_pattern("stand").all()


def test_duty_factor_is_the_stance_fraction():
    for name in ("trot", "step", "pronk"):
        assert contact_pattern(name).mean() == pytest.approx(gaits.get_gait(name).duty, abs=0.01)


def test_feedforward_lifts_only_in_swing():
    g = gaits.get_gait("trot")
    n = 100
    clock = np.linspace(0, 1, n, endpoint=False, dtype=np.float32)
    phase = gaits.leg_phases(clock, np.tile(np.array(g.offsets, np.float32), (n, 1)))
    robot = get_robot("quadruped")
    ff = gaits.feedforward(phase, np.full(n, g.duty), np.full(n, 0.25), robot.leg_of_joint, robot.joint_dirs)
    ff = ff.reshape(n, 4, 3)
    stance = gaits.desired_contact(phase, np.full(n, g.duty))
    assert np.allclose(ff[stance], 0.0)
    assert ff[..., 1].max() == pytest.approx(0.25, abs=0.01)
    assert np.allclose(ff[..., 2], -2 * ff[..., 1])
    assert np.allclose(ff[..., 0], 0.0)


def test_unknown_gait_lists_valid_ones():
    with pytest.raises(ValueError, match="valid gaits: stand, step, trot, pace, bound, pronk"):
        gaits.get_gait("gallop")


def test_swing_lead_starts_the_lift_early_but_never_for_stand():
    phase = np.array([[0.43, 0.45, 0.5, 0.99]], np.float32)
    lift = gaits.swing_lift(phase, np.array([0.5]), lead=0.06)
    assert lift[0, 0] == 0.0 and lift[0, 1] > 0.0 and lift[0, 2] > lift[0, 1] and lift[0, 3] < 0.5
    assert np.all(
        gaits.swing_lift(np.array([[0.0, 0.5, 0.97, 0.99]], np.float32), np.array([1.0]), 0.06) == 0
    )
