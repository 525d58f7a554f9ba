"""Tracker sources: replay timing, OSC from python-osc's own client, the simulated human."""

import math
import time

import pytest
from pythonosc.udp_client import SimpleUDPClient

from bridges.tracker.sources.base import World
from bridges.tracker.sources.osc import OscSource
from bridges.tracker.sources.replay import ReplaySource
from bridges.tracker.sources.sim import SimHumanSource
from papac_net.model import ModelParams
from papac_net.task import Layout


def test_replay_releases_samples_at_their_original_timing(tmp_path):
    f = tmp_path / "paths.csv"
    f.write_text(
        "trial,actor,t_s,x_m,y_m,z_m\n"
        "0,human,10.00,0.1,0.2,0.0\n0,papac,10.00,0.5,0.5,0.0\n"
        "0,human,10.50,0.2,0.2,0.0\n0,human,11.00,0.3,0.2,0.0\n"
    )
    src = ReplaySource(f, actor="human")
    w = World()
    assert [s.p[0] for s in src.poll(100.0, w)] == [0.1]
    assert src.poll(100.49, w) == []
    assert [s.p[0] for s in src.poll(100.5, w)] == [0.2]
    assert [s.p[0] for s in src.poll(101.2, w)] == [0.3] and src.finished


@pytest.mark.parametrize(
    "text, match",
    [
        ("t_s,actor,x_m\n1,a,0\n", "missing column"),
        ("t_s,actor,x_m,y_m,z_m\n1,a,0,zero,0\n", "not a number"),
        ("t_s,actor,x_m,y_m,z_m\n2,a,0,0,0\n1,a,0,0,0\n", "backwards"),
        ("t_s,actor,x_m,y_m,z_m\n1,a,nan,0,0\n", "non-finite"),
        ("t_s,actor,x_m,y_m,z_m\n1,a,0,0\n", "short row"),
    ],
)
def test_replay_refuses_bad_files_clearly(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        ReplaySource(f)


def _drain(src, n, timeout=2.0):
    got, t0 = [], time.monotonic()
    while len(got) < n and time.monotonic() - t0 < timeout:
        got += src.poll(time.monotonic(), World())
        time.sleep(0.005)
    return got


def test_osc_source_takes_python_osc_messages_and_counts_garbage():
    src = OscSource("127.0.0.1", 0)
    try:
        client = SimpleUDPClient(*src.address)
        client.send_message("/papac/human/hand", [0.1, 0.2, 0.0])
        client.send_message("/papac/human/hand", [0.3, 0.2, 0.01, 1.0, 0.0, 0.0])
        client.send_message("/papac/human/hand", [0.1, 0.2])  # arity
        client.send_message("/papac/human/hand", ["x", 0.2, 0.0])  # type
        client.send_message("/papac/human/hand", [float("nan"), 0.2, 0.0])  # value
        client.send_message("/papac/human/hand", [1e6, 0.2, 0.0])  # absurd
        client.send_message("/other/thing", [0.0, 0.0, 0.0])  # address
        got = _drain(src, 2)
        time.sleep(0.1)
        # OSC floats are 32-bit.
        assert [s.p for s in got] == [pytest.approx((0.1, 0.2, 0.0)), pytest.approx((0.3, 0.2, 0.01))]
        assert got[1].vel == (1.0, 0.0, 0.0) and all(s.actor == "human" for s in got)
        assert dict(src.rejected) == {"arity": 1, "type": 1, "value": 2, "address": 1}
    finally:
        src.close()


def test_sim_source_reports_at_its_rate_and_reaches_for_a_free_disc():
    src = SimHumanSource("human", ModelParams(), Layout(), seed=1, rate_hz=100.0)
    w = World(
        phase="free",
        trial=0,
        disc_x=-0.6,
        disc_y=0.5,
        target_x=0.6,
        target_y=0.75,
        sides={"human": "B", "papac": "A"},
        agent_hand=(0.3, 0.15, 0.0, 0.0),
        agent_present=True,
    )
    samples, t = [], 1000.0
    for _ in range(1500):  # 1.5 s of wall clock, polled every ms
        t += 0.001
        samples += src.poll(t, w)
    assert 140 <= len(samples) <= 160  # 100 Hz
    start, end = samples[0].p, samples[-1].p
    d0 = ((start[0] + 0.6) ** 2 + (start[1] - 0.5) ** 2) ** 0.5
    d1 = ((end[0] + 0.6) ** 2 + (end[1] - 0.5) ** 2) ** 0.5
    assert d1 < 0.3 * d0  # the human (nearer than PAPAc) went for the disc


def test_a_sim_output_replays_as_the_tracked_person(tmp_path):
    """``papac sim --out`` names the simulated person ``partner``; ``--from-actor`` replays
    those rows as the networked ``human``, and a file without the actor is refused."""
    import argparse

    from bridges.tracker.sources import replay

    f = tmp_path / "paths.csv"
    f.write_text("trial,actor,t_s,x_m,y_m,z_m\n0,partner,1.0,0.1,0.7,0.0\n0,papac,1.0,0.3,0.1,0.0\n")
    args = argparse.Namespace(file=f, actor="human", from_actor="partner", loop=False)
    src = replay.make(args)
    assert [(s.actor, s.p) for s in src.poll(0.0, World())] == [("human", (0.1, 0.7, 0.0))]
    with pytest.raises(ValueError, match="no samples for actor 'human'"):
        replay.make(argparse.Namespace(file=f, actor="human", from_actor=None, loop=False))


def test_with_an_arm_at_the_table_the_sim_person_walks_round_and_waits_for_room():
    from bridges.tracker.sources.sim import ROOM_M, WALK_MAX_S, WALK_S

    layout = Layout()
    a_rest = layout.side("A").rest_centre
    src = SimHumanSource("human", ModelParams(), layout, seed=1, rate_hz=100.0)
    w = World(phase="pause", trial=0, sides={"human": "B", "papac": "A"}, agent_present=True, bridged=True)
    w.agent_hand = (*a_rest, 0.0, 0.0)
    t = 1000.0

    def run(seconds):
        nonlocal t
        out = []
        for _ in range(int(seconds / 0.001)):
            t += 0.001
            out += src.poll(t, w)
        return out

    run(0.2)
    w.sides = {"human": "A", "papac": "B"}  # a new block: the sides swap
    walk = run(WALK_S + 0.5)  # the arm's hand still on side A's resting place
    assert walk and all(s.p[0] > layout.length / 2 for s in walk), "the hand stayed off the table"
    w.agent_hand = (a_rest[0], a_rest[1] + ROOM_M + 0.05, 0.0, 0.0)  # it has made room
    back = run(0.05)
    assert math.dist(back[-1].p[:2], a_rest) < 0.3, back[-1]  # at the new side's resting region
    # Without room it comes back anyway after WALK_MAX_S.
    w.sides, w.agent_hand = {"human": "B", "papac": "A"}, (*layout.side("B").rest_centre, 0.0, 0.0)
    off = run(WALK_MAX_S - 0.1)
    assert all(s.p[0] > layout.length / 2 for s in off)
    assert run(0.2)[-1].p[0] < layout.length / 2


def test_with_an_arm_at_the_table_the_sim_person_keeps_to_the_table_and_knows_the_arms_base():
    from papac_net.model.keepout import KeepOut

    base = KeepOut(-0.14, 0.26, 0.17, 0.0, -1.0)
    src = SimHumanSource("human", ModelParams(), Layout(), seed=1, rate_hz=100.0)
    w = World(phase="free", trial=0, disc_x=-0.6, disc_y=0.5, target_x=0.6, target_y=0.75, agent_present=True)
    w.sides, w.agent_hand, w.keep_out = {"human": "B", "papac": "A"}, (0.3, 0.15, 0.0, 0.0), base
    src.poll(1000.0, w)
    assert src.hand.table is None and src._per.co_keep_out is None  # no bridge: as in papac sim
    w.bridged = True
    src.poll(1000.01, w)
    lay = Layout()
    assert src.hand.table == (-0.825, 0.825, 0.0, 0.836) == lay.bounds
    assert src._per.co_keep_out == base
    # Swinging wide of side B's edge, the hand slides along it instead.
    src.hand.x, src.hand.y, src.hand.phi, src.hand.v = 0.0, 0.83, 1.57, 1.5
    for i in range(200):
        src.poll(1000.02 + 0.001 * i, w)
        assert 0.0 <= src.hand.y <= lay.width
