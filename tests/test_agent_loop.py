"""The agent node's period with a motion bridge, without a network: re-anchoring that the
bridge accepts, a side change, and the avoidance switched on by a fresh bridge state."""

import logging
import math
from types import SimpleNamespace

from papac_net.model import HandAgent, ModelParams
from papac_net.model.leash import leash_cap
from papac_net.nodes.agent_node import DRAWN_M, REANCHOR_SPEED_MPS, AgentLoop, Inputs
from papac_net.task import load_task_config

P = ModelParams()
LAYOUT = load_task_config().layout
PERIOD = 1 / 120
# The bridge's jump test with deploy/motion.toml: per axis, 2 m/s times the time since
# the last accepted setpoint plus 2 cm.
JUMP_BOUND = 2.0 * PERIOD + 0.02


class Out:
    def __init__(self) -> None:
        self.sent: list[dict] = []

    def send(self, **fields) -> None:
        self.sent.append(fields)


def _loop(bridged: bool = True, agent: HandAgent | None = None):
    node = SimpleNamespace(log=logging.getLogger("test"), inbox=SimpleNamespace(rejected_counts=dict))
    inp = Inputs()
    inp.view.sides = {"papac": "A", "human": "B"}
    sp = Out()
    agent = HandAgent(P.agent, dt=P.dt) if agent is None else agent
    loop = AgentLoop("papac", agent, inp, LAYOUT, node, 0.25, sp, Out(), None, bridged=bridged)
    return loop, inp, sp


def _ticks(loop, n, start):
    t = start
    for _ in range(n):
        t += PERIOD
        loop.tick(t)
    return t


def test_a_held_hand_is_re_anchored_within_what_the_bridge_accepts():
    loop, inp, sp = _loop()
    t = _ticks(loop, 1, loop.model_t)
    x0, y0 = sp.sent[-1]["p"][:2]
    # The bridge stops the hand 0.3 m behind the model (say a protective stop).
    with inp.lock:
        inp.actual, inp.actual_arrival = (x0 - 0.3, y0, 0.0, 0.0), t + 1.0
        inp.bridge_mode = "protective_stop"
    before = len(sp.sent)
    t = _ticks(loop, 40, t)
    path = [s["p"] for s in sp.sent[before - 1 :]]
    steps = [max(abs(b[0] - a[0]), abs(b[1] - a[1])) for a, b in zip(path, path[1:])]
    # Before, the model jumped there in one period: the bridge refused that setpoint and
    # every one after it for (0.3 - 0.02) / 2 = 0.14 s, which is a watchdog stop.
    assert max(steps) <= REANCHOR_SPEED_MPS * PERIOD + 1e-9 < JUMP_BOUND
    assert math.hypot(path[-1][0] - (x0 - 0.3), path[-1][1] - y0) < 1e-3  # and it gets there


def test_after_a_side_change_the_old_sides_hand_is_not_followed():
    loop, inp, sp = _loop()
    t = _ticks(loop, 2, loop.model_t)
    a_rest = LAYOUT.side("A").rest_centre
    b_rest = LAYOUT.side("B").rest_centre
    with inp.lock:
        inp.view.sides = {"papac": "B", "human": "A"}
        # The bridge brakes the arm on side A (a watchdog stop while it relocates).
        inp.actual, inp.actual_arrival, inp.bridge_mode = (*a_rest, 0.0, 0.0), t + 10.0, "watchdog_stop"
    t = _ticks(loop, 30, t)
    x, y = sp.sent[-1]["p"][:2]
    assert math.hypot(x - b_rest[0], y - b_rest[1]) < 0.05, (x, y)  # not dragged back to side A
    assert loop.relocating
    # The bridge has relocated: it counts it and re-seats the hand at B's resting centre.
    with inp.lock:
        inp.relocations = 1
        inp.actual = (b_rest[0] + 0.2, b_rest[1], 0.0, 0.0)
    t = _ticks(loop, 1, t)
    assert not loop.relocating


def test_avoidance_is_on_only_while_bridged_and_the_bridge_state_is_fresh():
    loop, inp, _ = _loop()
    t = _ticks(loop, 1, loop.model_t)
    assert not loop.per.avoid  # no bridge state yet
    with inp.lock:
        inp.bridge_arrival, inp.s_p = t + PERIOD, 0.2
    t = _ticks(loop, 1, t)
    assert loop.per.avoid and loop.per.s_p == 0.2
    t = _ticks(loop, 20, t)  # 0.17 s without a bridge state
    assert not loop.per.avoid
    unbridged, inp2, _ = _loop(bridged=False)
    with inp2.lock:
        inp2.bridge_arrival = unbridged.model_t + PERIOD
    _ticks(unbridged, 1, unbridged.model_t)
    assert not unbridged.per.avoid


def test_a_model_beyond_the_leash_of_a_hand_standing_still_is_re_anchored():
    """The arm cannot reach the setpoint (next to its own base, say) and stands still 0.11 m
    from the model: between the leash (0.08 m) and the re-anchoring lag (0.15 m).  The
    leash lets the model go no faster than that hand, 0 m/s, so without re-anchoring
    neither would move again; after STUCK_S the model is brought to the hand (from where
    it sets out for its goal again).  A hand that is following (moving) is left alone."""
    for speed, drawn in ((0.0, True), (0.3, False)):
        loop, inp, sp = _loop()
        t = _ticks(loop, 1, loop.model_t)
        x0, y0 = sp.sent[-1]["p"][:2]
        hand = (x0 - 0.11, y0)
        with inp.lock:
            inp.actual, inp.actual_arrival = (*hand, 0.0, speed), t + 10.0
        before = len(sp.sent)
        t = _ticks(loop, int(0.5 / PERIOD), t)
        nearest = min(math.dist(s["p"][:2], hand) for s in sp.sent[before:])
        assert (nearest < DRAWN_M + 1e-6) is drawn, (speed, nearest)
        assert loop.drawing is False or drawn


def test_after_a_brake_and_go_the_leash_is_close_for_a_while():
    """A second workspace-guard brake (the bridge's counter moves on) within close_s of the
    first shortens the leash to close_leash for close_s: a model 6 cm ahead of a hand
    moving at 0.3 m/s may then go no faster than that hand; otherwise, and once close_s
    has passed, (leash - lag) / leash_time faster.  One brake alone leaves the leash."""
    follow = P.agent.follow
    loop, inp, sp = _loop()
    t = _ticks(loop, 1, loop.model_t)

    def cap(t, brakes):
        """The speed cap of one tick with the real hand 6 cm behind the model at 0.3 m/s."""
        with inp.lock:
            inp.actual, inp.actual_arrival = (loop.agent.x - 0.06, loop.agent.y, 0.0, 0.3), t + 1.0
            inp.wall_brakes = brakes
        return _ticks(loop, 1, t), loop.per.speed_cap

    free = leash_cap(0.06, 0.3, follow.leash, follow.leash_time)
    assert free > 0.3 + 1e-6 and follow.close_leash < 0.06 < follow.leash
    t, before = cap(t, 0)
    assert math.isclose(before, free), before
    t, once = cap(t, 1)
    assert math.isclose(once, free), once  # one brake: the leash as it is
    t = _ticks(loop, int(1.5 * follow.close_s / PERIOD), t)
    t, late = cap(t, 2)
    assert math.isclose(late, free), late  # a second one, but not within close_s
    t, again = cap(t, 3)
    assert again == 0.3, again  # brake and go: beyond the close leash, no faster than the hand
    t = _ticks(loop, int(0.5 * follow.close_s / PERIOD), t)
    t, still = cap(t, 3)
    assert still == 0.3, still
    t = _ticks(loop, int(follow.close_s / PERIOD), t)
    t, after = cap(t, 3)  # no brake since: the leash is back
    assert math.isclose(after, free), after


def _setting_off_toward_the_edge(bridged: bool) -> tuple[float, float | None]:
    """PAPAc's model hand setting off for the disc from a resting spot 3 cm inside its
    resting region's edge, facing its own edge (eq 6 turns it in an arc): the lowest y (m)
    it reaches, and when (s) it is within contact of the disc (None: not within 2 s)."""
    loop, inp, _ = _loop(bridged=bridged)
    t = _ticks(loop, 1, loop.model_t)  # seated on side A
    a = loop.agent
    a.x, a.y, a.phi = 0.43, 0.08, -math.pi / 2
    v = inp.view
    v.trial, v.phase, v.holder = 0, "free", None
    v.disc_x, v.disc_y = LAYOUT.disc_x, 0.42
    v.target_x, v.target_y = LAYOUT.target_x, LAYOUT.target_y[2]
    lowest = math.inf
    for k in range(int(2.0 / PERIOD)):
        t = _ticks(loop, 1, t)
        lowest = min(lowest, a.y)
        if math.hypot(a.x - v.disc_x, a.y - v.disc_y) < LAYOUT.contact_radius:
            return lowest, (k + 1) * PERIOD
    return lowest, None


def test_a_bridged_hand_setting_off_the_wrong_way_stays_on_the_table():
    # The bridge refuses setpoints off its workspace (y >= -0.1 m by default), and 0.1 s of
    # refusals is a watchdog stop: seen in the whole loop with the avatar.
    lowest, t_free = _setting_off_toward_the_edge(bridged=False)
    assert lowest < -0.02  # the swing, unbridged
    lowest, t_kept = _setting_off_toward_the_edge(bridged=True)
    assert lowest >= 0.0
    # It slides along the edge, not stuck on it: at the disc as soon as the free swing.
    assert t_free is not None and t_kept is not None and t_kept <= t_free + 0.05, (t_kept, t_free)
