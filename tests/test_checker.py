"""The independent command-stream checker catches what it claims to catch."""

import math

import pytest

from bridges.motion.checker import StreamChecker
from bridges.motion.drivers.avatar import AvatarDriver

DT = 0.001


def _checker():
    return StreamChecker(
        dt=DT, v_max=(2.0, 2.0, 1.0), a_max=(25.0, 25.0, 18.0), j_max=(600.0, 600.0, 400.0), min_separation=0.2
    )


def _smooth_stream(ck, n=500, v=1.0):
    for k in range(n):
        ck.command(k, (v * k * DT, 0.3, 0.0), (v, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_a_stream_within_limits_has_no_violation():
    ck = _checker()
    _smooth_stream(ck)
    assert ck.limit_violations == 0 and ck.pairs == 499 and ck.worst["v"] == pytest.approx(0.5)


@pytest.mark.parametrize(
    "v, a, a_next",
    [
        ((2.5, 0, 0), (0, 0, 0), (0, 0, 0)),  # too fast
        ((0, 0, 0), (0, 30.0, 0), (0, 30.0, 0)),  # too hard
        ((0, 0, 0), (0, 0, 0), (0, 0, 1.0)),
    ],
)  # jerk 1000 > 400 in z
def test_each_limit_is_caught(v, a, a_next):
    ck = _checker()
    ck.command(0, (0, 0, 0), v, a)
    ck.command(1, (0, 0, 0), (0, 0, 0), a_next)
    assert ck.limit_violations >= 1


def test_a_seq_gap_is_not_taken_for_jerk():
    ck = _checker()
    ck.command(0, (0, 0, 0), (0, 0, 0), (0, 0, 0))
    ck.command(5, (0, 0, 0), (0, 0, 0), (0, 2.0, 0))  # 2 m/s^2 over 5 periods is fine; over 1 it is not
    assert ck.limit_violations == 0 and ck.pairs == 0


def test_moving_inside_the_minimum_distance_is_a_separation_violation():
    ck = _checker()
    ck.human((0.0, 0.35, 0.0))
    ck.command(0, (0.0, 0.3, 0.0), (0.0, 0.0, 0.0), (0, 0, 0))  # at rest, 5 cm away: allowed
    assert ck.separation_violations == 0 and ck.min_separation_seen == pytest.approx(0.05)
    ck.command(1, (0.0, 0.3, 0.0), (0.01, 0.0, 0.0), (0, 0, 0))  # moving: not allowed
    assert ck.separation_violations == 1
    ck.human((0.0, 0.9, 0.0))
    ck.command(2, (0.0, 0.3, 0.0), (1.0, 0.0, 0.0), (0, 0, 0))  # far: fine
    assert ck.separation_violations == 1


def test_a_command_is_judged_against_the_human_sample_current_when_it_was_sent():
    ck = _checker()
    moving = (0.5, 0.0, 0.0)
    ck.human((0.0, 0.9, 0.0), t=10.00)  # far away when the command was sent...
    ck.human((0.0, 0.35, 0.0), t=10.05)  # ...and only 5 cm away 50 ms later, handled first here
    ck.command(0, (0.0, 0.3, 0.0), moving, (0, 0, 0), t=10.01)
    assert ck.separation_violations == 0 and ck.min_separation_seen == pytest.approx(0.6)
    ck.command(1, (0.0, 0.3, 0.0), moving, (0, 0, 0), t=10.06)  # sent once the hand was near: a violation
    assert ck.separation_violations == 1
    ck.command(2, (0.0, 0.3, 0.0), moving, (0, 0, 0), t=9.0)  # before any human sample: nothing to judge
    assert ck.separation_violations == 1 and ck.samples == 3
    ck.command(3, (0.0, 0.3, 0.0), moving, (0, 0, 0))  # unstamped: the latest sample handled
    assert ck.separation_violations == 2


def test_avatar_follows_exactly_and_refuses_garbage():
    d = AvatarDriver((0.3, 0.15, 0.0))
    d.start()
    d.command((0.4, 0.2, 0.01), (0, 0, 0), (0, 0, 0))
    assert d.actual() == (0.4, 0.2, 0.01)
    with pytest.raises(ValueError):
        d.command((math.nan, 0.2, 0.0), (0, 0, 0), (0, 0, 0))
    assert d.actual() == (0.4, 0.2, 0.01)
