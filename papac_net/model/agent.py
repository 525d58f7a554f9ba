"""A pick-and-place hand driven by behavioural and affordance dynamics (PAPAc, Fig. 1).

One :class:`HandAgent` is one actor's right hand on the table: the movement loop (eq 6
heading, eq 7 speed) steers it toward the current sub-goal, and the affordance loop (eq 8
with eq 9 and eq 10) picks that sub-goal:

    rest -> pickup -> (target | pass location) -> rest

PAPAc is a HandAgent with PAPAc's parameters; the simulated human (``human.py``) is the
same family with human parameters, perception delay and noise.  The agent integrates its
own hand with a fixed step and only *perceives* the world through :class:`Perception`,
which the caller refreshes before every :meth:`HandAgent.step`.  Deterministic for a seed.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from papac_net.model import decision
from papac_net.model.angles import wrap
from papac_net.model.avoid import avoid_term, goal_fade
from papac_net.model.keepout import KeepOut, approach_cap, steer_point, turn_slowing
from papac_net.model.margin import approach_cap as margin_cap
from papac_net.model.params import HandModelParams

_exp, _atan2, _hypot, _cos, _sin, _sqrt = math.exp, math.atan2, math.hypot, math.cos, math.sin, math.sqrt
_PI = math.pi


class Goal(IntEnum):
    """The sub-goal the hand is moving to."""

    REST = 0
    PICKUP = 1
    TARGET = 2
    PASS = 3


class Disc(IntEnum):
    """The disc as one actor sees it."""

    ABSENT = 0  # between trials
    FREE = 1  # on the table, nobody holds it
    MINE = 2  # in my hand
    THEIRS = 3  # in the co-actor's hand


# Plain-int aliases: enum attribute lookups cost more than the arithmetic on the hot path.
_REST, _PICKUP, _TARGET, _PASS = int(Goal.REST), int(Goal.PICKUP), int(Goal.TARGET), int(Goal.PASS)
_ABSENT, _FREE, _MINE, _THEIRS = int(Disc.ABSENT), int(Disc.FREE), int(Disc.MINE), int(Disc.THEIRS)


def _push_above(
    gx: float, gy: float, ox: float, oy: float, room: float, edge: float, low: bool
) -> tuple[float, float]:  # fmt: skip
    """(gx, gy) pushed out to ``room`` (m) from (ox, oy), but kept on the table side of
    the line y = ``edge`` (m; ``low``: y >= edge, else y <= edge): a point the push would
    take past it stays on the line and slides along x instead, away from (ox, oy)."""
    gx, gy = _push(gx, gy, ox, oy, room)
    if (gy < edge) if low else (gy > edge):
        gy = edge
        dy = edge - oy
        if dy * dy < room * room:
            dx = gx - ox
            reach = _sqrt(room * room - dy * dy)
            if dx * dx < reach * reach:
                gx = ox + (reach if dx > 0.0 or (dx == 0.0 and ox < 0.0) else -reach)
    return gx, gy


def _push_off_way(
    gx: float, gy: float, ax: float, ay: float, bx: float, by: float, room: float, edge: float, low: bool
) -> tuple[float, float]:  # fmt: skip
    """(gx, gy) pushed out to ``room`` (m) from the segment (ax, ay) -> (bx, by), square to
    it toward the line y = ``edge`` (m; ``low``: the table side is y >= edge), and no
    further than that line: as far off the way as the resting region allows.

    Toward the edge, not radially and not along it: a hand beside a target by its own
    edge is not sent across the table, nor along the way toward the disc."""
    sx, sy = bx - ax, by - ay
    L = _sqrt(sx * sx + sy * sy)
    if L < 1e-9:
        return gx, gy
    nx, ny = -sy / L, sx / L
    if (ny > 0.0) == low:  # the normal pointing at my edge
        nx, ny = -nx, -ny
    u = ((gx - ax) * sx + (gy - ay) * sy) / (L * L)
    u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
    h = (gx - ax - u * sx) * nx + (gy - ay - u * sy) * ny  # m: how far to my edge's side of the way
    if h < room:
        f = room - h
        if ny != 0.0 and ((gy + ny * f < edge) if low else (gy + ny * f > edge)):
            f = (edge - gy) / ny  # as far as the edge; (gy already past it: f < 0, back onto it)
        gx, gy = gx + nx * f, gy + ny * f
    return gx, gy


def _clear_of(ko: KeepOut | None, x: float, y: float, margin: float) -> bool:
    """Whether (x, y) m lies more than ``margin`` (m) outside the zone ``ko`` (True: no zone)."""
    return ko is None or _hypot(x - ko.cx, y - ko.cy) > ko.radius + margin


def _push(gx: float, gy: float, ox: float, oy: float, room: float) -> tuple[float, float]:
    """The point (gx, gy) pushed radially out to ``room`` (m) from (ox, oy) if nearer."""
    rx, ry = gx - ox, gy - oy
    d2 = rx * rx + ry * ry
    if 1e-18 < d2 < room * room:
        d = _sqrt(d2)
        return gx + rx / d * (room - d), gy + ry / d * (room - d)
    return gx, gy


@dataclass(slots=True)
class Perception:
    """What one hand perceives this step (table frame, m and m/s).  Mutable, reused."""

    disc: int = Disc.ABSENT
    disc_x: float = 0.0
    disc_y: float = 0.0
    passed_by_me: bool = False  # the free disc was released by my own pass
    passed_to_take: bool = False  # the free disc was released by the co-actor's pass: mine to take
    passed_to_me: bool = False  # the disc I hold was passed to me
    target_x: float = 0.0
    target_y: float = 0.0
    coactor_present: bool = False  # is there a co-actor at the table at all
    coactor_known: bool = False  # is its hand position known (fresh) now
    co_x: float = 0.0
    co_y: float = 0.0
    co_vx: float = 0.0
    co_vy: float = 0.0
    held: bool = False  # the motion bridge is holding my hand back (stopped or lagging)
    keep_out: KeepOut | None = None  # where my own hand cannot go (an arm's base): go round it
    co_keep_out: KeepOut | None = None  # the co-actor's, a robot arm's base: no pass is put down by it
    # A motion bridge is in the loop: avoid the co-actor's moving hand (avoid.py) and keep
    # a separation (margin.py), to the bridge's S_p (m) if known (nan: own clearance).
    avoid: bool = False
    s_p: float = math.nan
    # The real hand can be followed no faster than this (m/s; leash.py): eq 7's target
    # speed is capped here.  inf: no cap (no bridge, or the real hand not known).
    speed_cap: float = math.inf


@dataclass(frozen=True, slots=True)
class Seat:
    """Where an actor stands: its side and resting region (table frame, m)."""

    side: str  # "A" or "B"
    rest_centre: tuple[float, float]
    rest_size: tuple[float, float]  # full extent in x and y of the rectangle rests are drawn in


@dataclass(slots=True)
class SubMovement:
    """One movement toward one sub-goal, for the velocity-profile and heading figures."""

    goal: int
    t0: float  # s
    heading_error0: float  # rad, |phi - theta_g| when the sub-goal was set
    t_peak: float = 0.0  # s, time of the speed peak
    v_peak: float = 0.0  # m/s
    t_end: float = 0.0  # s: arrival, or the next sub-goal
    arrived: bool = False
    achieved: bool = False  # ended by reaching its sub-goal (contact, completion, release, rest)
    path_length: float = 0.0  # m
    chord: float = 0.0  # m, straight-line distance start to goal


@dataclass(slots=True)
class HandAgent:
    """One actor's hand and decisions.  Call :meth:`seat`, then :meth:`new_trial` per trial."""

    params: HandModelParams
    dt: float = 0.001
    seed: int = 0
    record_submovements: bool = False
    # -- hand state (table frame) --
    x: float = 0.3
    y: float = 0.15
    z: float = 0.0
    phi: float = 0.0  # heading, rad
    phi_dot: float = 0.0  # rad/s
    v: float = 0.0  # speed, m/s
    v_dot: float = 0.0  # m/s^2
    z_dot: float = 0.0  # m/s
    vx: float = 0.0  # m/s, v (cos phi, sin phi) after the last step
    vy: float = 0.0
    # -- affordance state (eq 8), kept across decisions --
    x_s: float = 0.0  # pick mode: < 0 pick it up, > 0 leave it
    x_p: float = -1.0  # pass mode: < 0 carry alone, > 0 pass
    alpha_s: float = 0.0
    alpha_p: float = 0.0
    # -- sub-goal state --
    goal: int = Goal.REST
    t: float = 0.0
    seat_: Seat | None = None
    rest_x: float = 0.3
    rest_y: float = 0.15
    pass_x: float = 0.33
    pass_y: float = 0.53
    releasing: bool = False
    release_x: float = 0.0
    release_y: float = 0.0
    t_free: float = 0.0  # s a free disc has waited
    passes: int = 0
    gain: float = 1.0  # per-movement C_v multiplier (motor variability)
    submovements: list[SubMovement] = field(default_factory=list)
    # (x_min, x_max, y_min, y_max) m: the hand stays within it (None: anywhere).  Set with
    # a motion bridge in the loop, which refuses setpoints off its workspace.
    table: tuple[float, float, float, float] | None = None
    _held: bool = False
    _side: float = 0.0  # the side to pass the co-actor's hand on (avoid.py); 0: none yet
    _current: SubMovement | None = None
    rng: random.Random = field(init=False)  # trial-level draws: rest and pass locations
    _noise: np.random.Generator = field(init=False)  # per-step white noise, drawn in blocks
    _gbuf: list[float] = field(init=False)
    _motor_noise: bool = field(init=False)  # any heading or speed noise to draw each step

    def __post_init__(self) -> None:
        self._motor_noise = bool(self.params.noise.heading_noise or self.params.noise.speed_noise)
        self.rng = random.Random(self.seed)
        self._noise = np.random.default_rng(self.seed)
        self._gbuf = []

    def _gauss(self) -> float:
        """A standard normal draw (blocks from numpy: ~20x cheaper per draw than random.gauss)."""
        buf = self._gbuf
        if not buf:
            buf.extend(self._noise.standard_normal(4096).tolist())
        return buf.pop()

    # ------------------------------------------------------------------ setup
    def seat(self, seat: Seat, place_at_rest: bool = False) -> None:
        """Stand at ``seat`` (a side switch); optionally put the hand at its rest centre."""
        self.seat_ = seat
        self.rest_x, self.rest_y = seat.rest_centre
        if place_at_rest:
            self.x, self.y, self.z = seat.rest_centre[0], seat.rest_centre[1], 0.0
            # Facing across the table: +y from side A, -y from side B.
            self.phi = _PI / 2 if seat.side == "A" else -_PI / 2
            self.phi_dot = self.v = self.v_dot = self.vx = self.vy = 0.0

    def new_trial(self) -> None:
        """Re-draw this trial's resting location and pass location (the paper's variation)."""
        s = self.seat_
        if s is None:
            raise RuntimeError("seat() the agent before new_trial()")
        rng = self.rng
        self.rest_x = s.rest_centre[0] + (rng.random() - 0.5) * s.rest_size[0]
        self.rest_y = s.rest_centre[1] + (rng.random() - 0.5) * s.rest_size[1]
        pp = self.params.passing
        cx, cy = pp.centre_A if s.side == "A" else pp.centre_B
        r = pp.spread_median * math.exp(pp.spread_sigma * rng.gauss(0.0, 1.0))
        a = rng.uniform(-_PI, _PI)
        self.pass_x, self.pass_y = cx + r * _cos(a), cy + r * _sin(a)

    # --------------------------------------------------------------- outputs
    @property
    def position(self) -> tuple[float, float, float]:
        """Hand position (m, table frame)."""
        return (self.x, self.y, self.z)

    @property
    def velocity(self) -> tuple[float, float, float]:
        """Hand velocity (m/s, table frame)."""
        return (self.vx, self.vy, self.z_dot)

    def goal_position(self, per: Perception) -> tuple[float, float]:
        """Where the current sub-goal is (m, table frame)."""
        g = self.goal
        if g == Goal.PICKUP:
            return per.disc_x, per.disc_y
        if g == Goal.TARGET:
            return per.target_x, per.target_y
        if g == Goal.PASS:
            return self.pass_x, self.pass_y
        return self.rest_x, self.rest_y

    def reanchor(self, x: float, y: float, z: float | None = None, speed: float | None = None) -> None:
        """Move the model's hand to where the real hand is (a bridge held it back).

        ``speed`` (m/s), the real hand's: the model does not keep a speed the real hand
        was not allowed to have, so it does not lunge when released.
        """
        self.x, self.y = x, y
        if z is not None:
            self.z = z
        if speed is not None and speed < self.v:
            self.v, self.v_dot = speed, 0.0

    # ---------------------------------------------------------- the dynamics
    def _decide(self, per: Perception) -> int:
        """Affordance loop: advance eq 8 for the live decision and return the sub-goal."""
        p = self.params.decision
        dt = self.dt
        disc = per.disc
        if disc == _MINE:
            self.t_free = 0.0
            if not self._held:  # just picked up: eq 10 is set by this trial's target
                self._held = True
                d_p = _hypot(per.target_x - self.rest_x, per.target_y - self.rest_y)
                self.alpha_p = (
                    decision.alpha_pass(d_p, p) if per.coactor_present else ((p.sigma_p - d_p / p.R_max) * p.delta_p)
                )  # dynamic reach when alone
            if self.releasing:
                return _REST
            if per.passed_to_me or not per.coactor_present:
                return _TARGET  # never pass a received disc back; never pass to nobody
            g = self._gauss() if p.noise else 0.0
            self.x_p = decision.integrate(self.x_p, self.alpha_p, dt, p, g)
            return _PASS if self.x_p > 0.0 else _TARGET
        self._held = False
        if disc == _FREE and not (per.passed_by_me and per.coactor_present):
            self.t_free += dt
            alone = not per.coactor_present
            if alone or per.coactor_known or per.passed_to_take:
                d_s = _hypot(per.disc_x - self.x, per.disc_y - self.y)
                # A disc handed to me is not contested: the passer's hand, still next to it
                # as it withdraws, does not count against me (eq 9's own term only).
                own = alone or per.passed_to_take
                d_sc = None if own else _hypot(per.disc_x - per.co_x, per.disc_y - per.co_y)
                self.alpha_s = decision.alpha_pick(d_s, d_sc, p, own) + p.impatience * self.t_free
                g = self._gauss() if p.noise else 0.0
                self.x_s = decision.integrate(self.x_s, self.alpha_s, dt, p, g)
            # A co-actor present but unseen (stale tracker): hold the current mode, do
            # not decide on a hand position we no longer know.
            return _PICKUP if self.x_s < 0.0 else _REST
        self.t_free = 0.0
        return _REST

    def _set_goal(self, goal: int, per: Perception) -> None:
        self.goal = goal
        gx, gy = self.goal_position(per)
        theta_g = _atan2(gy - self.y, gx - self.x)
        if self.params.heading.reset_on_subgoal:
            self.phi, self.phi_dot = theta_g, 0.0
        nz = self.params.noise
        self.gain = 1.0 + nz.gain_jitter * self.rng.gauss(0.0, 1.0) if nz.gain_jitter else 1.0
        if self.record_submovements:
            sm = self._current
            if sm is not None:
                prev = sm.goal
                sm.achieved = (
                    sm.arrived
                    if prev == _REST
                    else per.disc == _MINE
                    if prev == _PICKUP
                    else self.releasing
                    if prev == _PASS
                    else per.disc == _ABSENT
                )
                self._close_submovement()
            self._current = SubMovement(
                goal,
                self.t,
                abs(wrap(self.phi - theta_g)),
                t_peak=self.t,
                v_peak=self.v,
                chord=_hypot(gx - self.x, gy - self.y),
            )

    def _close_submovement(self) -> None:
        sm = self._current
        if sm is not None:
            if not sm.arrived:
                sm.t_end = self.t
            self.submovements.append(sm)
            self._current = None

    def _bridged_rest(self, gx: float, gy: float, per: Perception, room: float) -> tuple[float, float]:
        """The resting spot (m) with a motion bridge in the loop: ``avoid.goal_room`` (m)
        from where the co-actor is going, the target while it carries the disc and the
        disc I passed it (it needs the way there clear), then ``room`` (m) from the
        co-actor's hand, never nearer my own edge than my resting region (sliding along
        it instead)."""
        s = self.seat_
        if s is None:
            return _push(gx, gy, per.co_x, per.co_y, room)
        edge = s.rest_centre[1] + (-0.5 if s.side == "A" else 0.5) * s.rest_size[1]
        av = self.params.avoid
        goal_room = av.goal_room
        if goal_room and per.disc == _THEIRS:
            if av.off_way:  # off its way there too: a hand beside it slows the carrier as one at the target
                gx, gy = _push_off_way(
                    gx, gy, per.co_x, per.co_y, per.target_x, per.target_y, goal_room, edge, s.side == "A"
                )
            gx, gy = _push_above(gx, gy, per.target_x, per.target_y, goal_room, edge, s.side == "A")
        elif goal_room and per.disc == _FREE and per.passed_by_me:
            gx, gy = _push_above(gx, gy, per.disc_x, per.disc_y, goal_room, edge, s.side == "A")
        return _push_above(gx, gy, per.co_x, per.co_y, room, edge, s.side == "A")

    def _round_coactor(
        self, x: float, y: float, gx: float, gy: float, per: Perception, d_keep: float
    ) -> tuple[float, float]:
        """Where eq 6's goal direction aims (m): the sub-goal (gx, gy), or the tangent point
        round the co-actor's hand at ``d_keep`` (m) on the side away from the co-actor's
        arm.  The arm reaches the hand from the co-actor's own edge (+y from side A's hand
        for a co-actor on side B): a keep-out with its tail toward that edge (keepout.py)."""
        if not d_keep > 0.0:  # nothing kept (keep 0 and S_p 0): the goal itself
            return gx, gy
        tail = 1.0 if self.seat_.side == "A" else -1.0  # type: ignore[union-attr]
        return steer_point(KeepOut(per.co_x, per.co_y, d_keep, 0.0, tail), x, y, gx, gy)

    def step(self, per: Perception) -> None:
        """Advance the hand and its decisions by one fixed step ``dt`` (s)."""
        goal = self._decide(per)
        if goal != self.goal:
            self._set_goal(goal, per)
        prm = self.params
        hp, sp = prm.heading, prm.speed
        dt = self.dt
        x, y, phi = self.x, self.y, self.phi

        if goal == _REST:  # (goal_position, inlined: this is the hot path)
            gx, gy = self.rest_x, self.rest_y
            room = prm.avoid.make_room if per.avoid else prm.make_room
            if room and per.coactor_known:
                if per.avoid:
                    gx, gy = self._bridged_rest(gx, gy, per, room)
                else:  # A person pulls the resting hand back from a hand closing in on it.
                    gx, gy = _push(gx, gy, per.co_x, per.co_y, room)
        elif goal == _PICKUP:
            gx, gy = per.disc_x, per.disc_y
        elif goal == _TARGET:
            gx, gy = per.target_x, per.target_y
        else:
            gx, gy = self.pass_x, self.pass_y
        dx, dy = gx - x, gy - y
        d_g = _hypot(dx, dy)
        sx, sy = gx, gy  # where eq 6's goal direction theta_g points
        avoid = per.avoid and per.coactor_present and per.coactor_known
        if avoid:
            av = prm.avoid
            s_p = per.s_p
            d_keep = s_p + av.keep if s_p == s_p else av.clearance  # (nan: no S_p, my own clearance)
            if av.go_round and self.seat_ is not None:  # the way round the co-actor's hand and arm
                sx, sy = self._round_coactor(x, y, gx, gy, per, d_keep)
        ko = per.keep_out
        going_round = False
        if ko is not None:  # the way round my own keep-out zone (keepout.py)
            px, py = sx, sy
            sx, sy = steer_point(ko, x, y, sx, sy, prm.keep_out.margin)
            going_round = sx != px or sy != py
        if sx != gx or sy != gy:
            dx, dy = sx - x, sy - y
        # Eq 6, goal term (inlined from heading.goal_term: this is the hot path).
        e = phi - _atan2(dy, dx) if d_g > 1e-9 else 0.0
        if e > _PI or e <= -_PI:
            e = wrap(e)
        acc = -hp.b_g * self.phi_dot - hp.k_g * e * (_exp(-hp.c1 * d_g) + hp.c2)
        closing = 0.0
        d_o = math.inf
        if avoid:  # a motion bridge in the loop: the moving obstacle (avoid.py)
            ox, oy = per.co_x - x, per.co_y - y
            d_o = _hypot(ox, oy)
            term, self._side = avoid_term(
                x,
                y,
                phi,
                self.v,
                _atan2(dy, dx),
                per.co_x,
                per.co_y,
                per.co_vx,
                per.co_vy,
                self._side,
                self.rest_x,
                self.rest_y,
                prm.avoid,
            )
            acc += term * goal_fade(_hypot(gx - per.co_x, gy - per.co_y), d_keep)
            if d_o > 1e-9:
                closing = -(ox * per.co_vx + oy * per.co_vy) / d_o
        elif per.coactor_present and per.coactor_known:
            ox, oy = per.co_x - x, per.co_y - y
            d_o = _hypot(ox, oy)
            if d_o > 1e-9:
                # Eq 6, obstacle term with exp(-c4 d) (the paper's exp(+c4 d) is a typo).
                eo = phi - _atan2(oy, ox)
                if eo > _PI or eo <= -_PI:
                    eo = wrap(eo)
                acc += hp.k_o * eo * _exp(-hp.c3 * abs(eo) - hp.c4 * d_o)
                closing = -(ox * per.co_vx + oy * per.co_vy) / d_o  # obstacle's approach speed
        # Eq 7 with the Discussion's slowing term (speed.target_speed, inlined).
        v_star = sp.C_v * self.gain * (1.0 - _exp(-d_g))
        if closing > 0.0 and sp.obstacle_slowing:
            s = 1.0 - sp.k_vo * closing * _exp(-sp.c_vo * d_o)
            v_star *= s if s > 0.0 else 0.0
        if ko is not None and _hypot(gx - ko.cx, gy - ko.cy) > ko.radius:  # (a sub-goal inside: go on)
            cap = approach_cap(ko, x, y, phi, prm.keep_out.approach_time)
            if v_star > cap:
                v_star = cap
        if going_round:  # turn, then go (keepout.turn_slowing)
            v_star *= turn_slowing(e, prm.keep_out.full_speed_angle)
        waiting = False  # a person held back by its own clearance from the robot's hand
        if avoid:  # keep the separation: the bridge's S_p plus a margin, or my own clearance
            # (PAPAc may go as near as its goal is; a person waits for the robot to make room.)
            goal_xy = (gx, gy) if s_p == s_p else None
            cap = margin_cap(x, y, phi, per.co_x, per.co_y, goal_xy, d_keep, av.tau_m, av.slide)
            if v_star > cap:
                v_star = cap
                waiting = goal_xy is None and _clear_of(per.co_keep_out, x, y, prm.keep_out.margin)
        if v_star > per.speed_cap:
            v_star = per.speed_cap
        vdd = -sp.b_v * self.v_dot - sp.k_v * (self.v - v_star)

        phi_dot = self.phi_dot + acc * dt
        v_dot = self.v_dot + vdd * dt
        if self._motor_noise:
            nz = prm.noise
            sq = _sqrt(dt)
            phi_dot += nz.heading_noise * sq * self._gauss()
            v_dot += nz.speed_noise * sq * self._gauss()
        v = self.v + v_dot * dt
        if v < 0.0:  # a speed, not a velocity: the hand does not back up
            v, v_dot = 0.0, max(v_dot, 0.0)
        phi += phi_dot * dt
        if phi > _PI or phi <= -_PI:
            phi = wrap(phi)
        step_len = v * dt
        c, s = _cos(phi), _sin(phi)
        nx, ny = x + step_len * c, y + step_len * s
        tb = self.table
        if tb is not None and not (tb[0] <= nx <= tb[1] and tb[2] <= ny <= tb[3]):
            # Eq 6 turns a hand setting off the wrong way in an arc, which from a resting
            # spot near the edge runs off the table; a bridge refuses such setpoints, and
            # 0.1 s of refusals is a watchdog stop.  The hand slides along the edge instead.
            nx = tb[0] if nx < tb[0] else tb[1] if nx > tb[1] else nx
            ny = tb[2] if ny < tb[2] else tb[3] if ny > tb[3] else ny
            self.vx, self.vy = (nx - x) / dt, (ny - y) / dt
            step_len = _hypot(nx - x, ny - y)  # the sub-movement's path: where the hand went
        else:
            self.vx, self.vy = v * c, v * s
        self.x, self.y = nx, ny
        self.phi, self.phi_dot, self.v, self.v_dot = phi, phi_dot, v, v_dot

        # Pass release: lift the hand near the pass location; stay lifted until clear.
        pp = prm.passing
        # Held back short of it (speed and separation monitoring keeps the hands apart, and
        # the pass location is near the co-actor's hand): release where the hand is.  So
        # does a person kept back by its own clearance from the robot's hand there: it puts
        # the disc down by the hand it passes to instead of waiting for it to make room
        # (not against the arm's base, where the arm cannot put its tool down).
        reach = pp.held_release_distance if per.held or waiting else pp.release_distance
        if self.goal == _PASS and d_g <= reach and not self.releasing:
            self.releasing = True
            self.release_x, self.release_y = x, y
            self.passes += 1
        if self.releasing:
            # Lower the hand only once clear of the released disc, and not while held back
            # (the real hand may still be over it).
            if not per.held and _hypot(x - self.release_x, y - self.release_y) > pp.clearance:
                self.releasing = False
            z_target = pp.lift_height if self.releasing else 0.0
            self.z_dot = (z_target - self.z) / pp.lift_tau
            self.z += self.z_dot * dt
        elif self.z != 0.0:  # settling back onto the table after a lift
            self.z_dot = -self.z / pp.lift_tau
            self.z += self.z_dot * dt
            if self.z < 1e-6:
                self.z = self.z_dot = 0.0
        self.t += dt

        sm = self._current
        if sm is not None:
            sm.path_length += step_len
            if v > sm.v_peak:
                sm.v_peak, sm.t_peak = v, self.t
            if not sm.arrived and d_g < prm.arrive_distance:
                sm.arrived, sm.t_end = True, self.t

    def finish(self) -> None:
        """Close the sub-movement in progress (end of a session)."""
        self._close_submovement()
