"""Every parameter of a pick-and-place hand model, as typed frozen dataclasses.

The same structure parameterises PAPAc and the simulated human co-actor (which adds
perception delay and noise).  Defaults are PAPAc's hand-scale values; where they depart
from the paper's or Fajen & Warren's numbers the field's ``source`` says why.  Loading
and validation live in :mod:`papac_net.config`; docs/parameters.md is generated from here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from papac_net.config import check_params, param

FW = "Fajen & Warren 2003 form; retuned for hand scale (docs/fidelity.md)"
CAL = "calibrated on the 2 x 150 protocol (docs/fidelity.md)"

# Every number with a physical meaning has a range that refuses absurd values (a typo, a
# wrong unit).  Damping b and stiffness k of eqs 6 and 7 are bounded so the 1 ms
# semi-implicit Euler step stays stable (b dt < 2 and k dt^2 < 4, with a wide margin):
# b <= 1000 1/s, k <= 1e5 1/s^2; reaches are within (0, 3] m, offsets of eqs 9-10 within
# [-10, 10] and their gains within (0, 100].


@dataclass(frozen=True, slots=True)
class HeadingParams:
    """Eq 6: heading dynamics, goal attraction and obstacle repulsion."""

    b_g: float = param(14.0, "1/s", FW, "(0, 1000]", "damping on turning rate")
    k_g: float = param(70.0, "1/s^2", FW, "(0, 1e5]", "goal stiffness")
    c1: float = param(0.4, "1/m", "Fajen & Warren 2003", "[0, 100]", "goal-distance decay of stiffness")
    c2: float = param(0.4, "1", "Fajen & Warren 2003", "(0, 10]", "stiffness floor (turning never stops)")
    k_o: float = param(60.0, "1/s^2", FW, "[0, 1e5]", "obstacle repulsion stiffness")
    c3: float = param(4.0, "1/rad", FW, "[0, 100]", "angular decay of repulsion")
    c4: float = param(
        12.0,
        "1/m",
        "sign fixed (paper prints exp(+c4 d), a typo); hand-scale value",
        "[0, 1000]",
        "distance decay of repulsion, exp(-c4 d)",
    )
    reset_on_subgoal: bool = param(
        False, "", "paper: off, to keep trajectories smooth", doc="snap heading to the new goal at sub-goal changes"
    )


@dataclass(frozen=True, slots=True)
class SpeedParams:
    """Eq 7: speed dynamics, plus the Discussion's slowing near a moving obstacle."""

    b_v: float = param(40.0, "1/s", CAL, "(0, 1000]", "damping on speed change")
    k_v: float = param(400.0, "1/s^2", CAL, "(0, 1e5]", "speed stiffness")
    C_v: float = param(
        2.6,
        "m/s",
        CAL + "; a hand faster than 10 m/s is not a hand",
        "positive & <= 10",
        "speed scale C_v in C_v (1 - exp(-d_g))",
    )
    obstacle_slowing: bool = param(
        True, "", "extension from the paper's Discussion", doc="slow down while the co-actor's hand closes in"
    )
    k_vo: float = param(
        1.5,
        "s/m",
        "extension; chosen so a 1 m/s approach at 0 m stops the hand",
        "[0, 100]",
        "slowing per m/s of closing speed",
    )
    c_vo: float = param(
        8.0, "1/m", "extension; slowing fades over ~0.1 m", "[0, 1000]", "distance decay of the slowing"
    )


@dataclass(frozen=True, slots=True)
class KeepOutParams:
    """Going round a keep-out zone the motion bridge reports (an arm's base; keepout.py)."""

    margin: float = param(
        0.08,
        "m",
        "ours: PAPAc's turning lag on a path along the zone's tangent (docs/model.md)",
        "[0, 1]",
        "steer round the zone at its radius plus this",
    )
    approach_time: float = param(
        0.15,
        "s",
        "ours: about the speed loop's response time (eq 7)",
        "(0, 10]",
        "speed toward the zone's centre at most (distance to its edge) / this",
    )
    full_speed_angle: float = param(
        1.05,
        "rad",
        "ours: the pace harness's carries round both arms' zones, 20-80 degrees tried (docs/fidelity.md)",
        "(0, 1.5]",
        "going round a zone, eq 7's speed is full only within this of eq 6's goal"
        " direction, falling as cos to none at a right angle",
    )


@dataclass(frozen=True, slots=True)
class AvoidParams:
    """Avoiding the co-actor's moving hand (avoid.py, margin.py): on only where a motion
    bridge is in the loop (``Perception.avoid``); eq 6's own obstacle term otherwise."""

    k_o: float = param(
        12000.0,
        "1/s^2",
        "ours: eq 6's form; beats the goal term within ~0.3 m, fades by ~0.5 m (docs/model.md)",
        "[0, 1e5]",
        "repulsion stiffness of the moving obstacle",
    )
    c3: float = param(2.0, "1/rad", "ours: eq 6's form (docs/model.md)", "[0, 100]", "angular decay of the repulsion")
    c4: float = param(12.0, "1/m", "ours: eq 6's form, exp(-c4 d) (docs/model.md)", "[0, 1000]", "distance decay")
    horizon: float = param(
        0.3,
        "s",
        "ours: about a reach's first half; the Discussion's velocity term",
        "[0, 2]",
        "look-ahead: the obstacle is taken where its velocity puts it after min(d_o / v, this)",
    )
    cone: float = param(
        0.15,
        "rad",
        "ours: symmetry break of eq 6 for an obstacle dead ahead",
        "[0, 1.5]",
        "inside this angle of the obstacle's direction the repulsion turns to one side at full strength",
    )
    keep: float = param(
        0.04,
        "m",
        "ours: above the bridge's resume margin (deploy/motion.toml), so a slowed approach never stops",
        "[0, 1]",
        "PAPAc closes in on the co-actor's hand down to the bridge's S_p plus this",
    )
    clearance: float = param(
        0.25,
        "m",
        "ours: the simulated human keeps a robot's hand this far off (no S_p to go by)",
        "[0, 1]",
        "without an S_p: close in on the co-actor's hand down to this distance",
    )
    tau_m: float = param(
        0.25,
        "s",
        "ours: slower than the bridge's slowed band allows, so the band rarely binds",
        "(0, 10]",
        "speed toward the co-actor's hand at most (distance - the kept distance) / this",
    )
    slide: float = param(
        0.05,
        "m/s",
        "ours: a hand at the kept distance, heading mostly across, slides round instead of stalling",
        "[0, 1]",
        "speed toward the co-actor's hand allowed at and inside the kept distance",
    )
    make_room: float = param(
        0.35,
        "m",
        "ours: yield first; beyond the other hand's clearance, so it never has to wait for room",
        "[0, 1]",
        "while resting, keep the rest goal at least this far from the co-actor's hand",
    )
    go_round: bool = param(
        False,
        "",
        "ours: a person goes round a robot's hand, not between it and the robot; PAPAc: off (docs/model.md)",
        doc="steer for the tangent round the co-actor's hand (the kept distance), on the side away from its owner",
    )
    goal_room: float = param(
        0.35,
        "m",
        "ours: yield first; the co-actor carrying the disc needs its target clear of my hand (as make_room)",
        "[0, 1]",
        "while resting and the co-actor holds the disc, keep the rest goal at least this far from the target (0: off)",
    )
    off_way: bool = param(
        True,
        "",
        "ours: a resting hand moves out of the carrier's way, not only off its goal (docs/model.md)",
        doc="with goal_room: keep the rest goal that far off the co-actor's straight way to the target, not only "
        "off the target",
    )


@dataclass(frozen=True, slots=True)
class FollowParams:
    """Following the real hand a motion bridge moves (leash.py): on only where a bridge is in the loop."""

    leash: float = param(
        0.08,
        "m",
        'ours: below the node\'s 15 cm re-anchoring lag (docs/model.md, "Keeping pace")',
        "[0, 1]",
        "the model's hand runs at most about this far ahead of the real hand (0: no leash)",
    )
    leash_time: float = param(
        0.2,
        "s",
        'ours: measured with both simulated arms (docs/model.md, "Keeping pace")',
        "(0, 10]",
        "the model may be faster than the real hand by (leash - lag) / this",
    )
    close_leash: float = param(
        0.04,
        "m",
        'ours: the Panda-like arm braking and going (docs/model.md, "Keeping pace")',
        "[0, 1]",
        "the leash for close_s after a brake and go: two workspace-guard brakes within close_s (0: off)",
    )
    close_s: float = param(
        0.5,
        "s",
        'ours: the Panda-like arm braking and going (docs/model.md, "Keeping pace")',
        "[0, 10]",
        "two workspace-guard brakes this close are a brake and go; the close leash then holds this long",
    )


@dataclass(frozen=True, slots=True)
class DecisionParams:
    """Eqs 8-10: affordance dynamics of the pick and the pass decisions.

    Sign convention (ours, the paper leaves it open): x < 0 is the *self* mode (pick the
    disc up / carry it to the target alone), x > 0 the *co-actor* mode (leave the disc to
    the co-actor / pass it).  alpha > 0 therefore favours acting oneself.
    """

    tau_x: float = param(
        0.05,
        "s",
        "ours: eq 8 is in dimensionless time; ~0.15 s to switch; below 20 ms the 1 ms Euler step of eq 8 "
        "is not stable for |alpha| up to 40",
        "[0.02, 10]",
        "time scale of eq 8",
    )
    sigma_s: float = param(1.0, "1", "eq 9", "[-10, 10]", "pick offset, own term")
    delta_s: float = param(10.0, "1", CAL, "(0, 100]", "pick gain, own term")
    R_s: float = param(0.7, "m", "human comfortable reach (paper: human-scaled)", "(0, 3]", "own reach for picking")
    sigma_sc: float = param(1.0, "1", "eq 9", "[-10, 10]", "pick offset, co-actor term")
    delta_sc: float = param(10.0, "1", CAL, "(0, 100]", "pick gain, co-actor term")
    R_sc: float = param(0.7, "m", "human comfortable reach", "(0, 3]", "co-actor reach")
    sigma_p: float = param(0.895, "1", CAL, "[-10, 10]", "pass offset")
    delta_p: float = param(6.0, "1", CAL, "(0, 100]", "pass gain")
    R_p: float = param(
        0.7, "m", "human comfortable reach (paper)", "(0, 3]", "reach for the pass decision with a co-actor"
    )
    R_max: float = param(
        1.2,
        "m",
        "dynamic reach (paper's Discussion): maximum reach when alone",
        "(0, 3]",
        "reach used when no co-actor is present",
    )
    impatience: float = param(
        0.2,
        "1/s",
        "ours: liveness, breaks the both-wait deadlock",
        "[0, 100]",
        "growth of alpha_s while a free disc waits",
    )
    noise: float = param(
        0.0, "1/sqrt(s)", "paper: noise optional; PAPAc runs without", "[0, 10]", "white-noise intensity on x"
    )


@dataclass(frozen=True, slots=True)
class PassParams:
    """Where and how a pass is made (the paper's pass locations and lift release)."""

    centre_A: tuple[float, float] = param(
        (0.33, 0.53), "m", "paper: PAPAc on side A", "[-3, 3]", doc="pass cluster centre when on side A (table frame)"
    )
    centre_B: tuple[float, float] = param(
        (0.33, 0.14), "m", "paper: PAPAc on side B", "[-3, 3]", doc="pass cluster centre when on side B"
    )
    spread_median: float = param(
        0.03, "m", "ours; paper: log-normal variation", "(0, 0.5]", "median radial offset from the cluster centre"
    )
    spread_sigma: float = param(
        0.5, "1", "ours; paper: log-normal variation", "(0, 3]", "log-normal shape of the radial offset"
    )
    release_distance: float = param(
        0.05, "m", "paper: release at a fixed distance", "(0, 0.5]", "lift when this close to the pass location"
    )
    lift_height: float = param(
        0.06, "m", "paper: small change along z; twice contact_height", "(0, 0.5]", "hand height while releasing"
    )
    lift_tau: float = param(
        0.04,
        "s",
        "ours; not shorter than the 1 ms step (Euler stability)",
        "[0.001, 10]",
        "time constant of the hand's z",
    )
    clearance: float = param(
        0.1, "m", "ours: twice the contact radius", "(0, 1]", "stay lifted until this far from the released disc"
    )
    held_release_distance: float = param(
        0.3,
        "m",
        "ours: safety monitoring may stop the hand short of the pass location",
        "(0, 1]",
        "release when the bridge holds the hand this close to the pass location",
    )


@dataclass(frozen=True, slots=True)
class NoiseParams:
    """Motor noise and perception delay: zero for PAPAc, set for the simulated human."""

    delay_s: float = param(
        0.0, "s", "PAPAc: none; human reaction times are 0.1-0.3 s", "[0, 2]", "perception-action delay"
    )
    heading_noise: float = param(
        0.0, "rad/s^1.5", "PAPAc: none", "[0, 100]", "white-noise intensity on the heading acceleration"
    )
    speed_noise: float = param(
        0.0, "m/s^1.5", "PAPAc: none", "[0, 10]", "white-noise intensity on the speed acceleration"
    )
    gain_jitter: float = param(0.0, "1", "PAPAc: none", "unit", "per-movement relative jitter of C_v")


@dataclass(frozen=True, slots=True)
class HandModelParams:
    """One actor's complete model: PAPAc, or (with noise and delay) the simulated human."""

    heading: HeadingParams = field(default_factory=HeadingParams)
    speed: SpeedParams = field(default_factory=SpeedParams)
    decision: DecisionParams = field(default_factory=DecisionParams)
    passing: PassParams = field(default_factory=PassParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    keep_out: KeepOutParams = field(default_factory=KeepOutParams)
    avoid: AvoidParams = field(default_factory=AvoidParams)
    follow: FollowParams = field(default_factory=FollowParams)
    arrive_distance: float = param(0.01, "m", "ours", "(0, 0.2]", "a sub-movement ends this close to its goal")
    make_room: float = param(
        0.0,
        "m",
        "ours: the simulated human pulls its resting hand back from a hand closing in; PAPAc: off",
        "[0, 1]",
        "while resting, keep the rest goal at least this far from the co-actor's hand",
    )


def _human_default() -> HandModelParams:
    return HandModelParams(
        speed=SpeedParams(C_v=3.2),
        decision=DecisionParams(noise=0.4),
        passing=PassParams(centre_A=(0.24, 0.62), centre_B=(0.33, 0.18)),
        noise=NoiseParams(delay_s=0.15, heading_noise=1.5, speed_noise=0.3, gain_jitter=0.1),
        avoid=AvoidParams(go_round=True),
        make_room=0.2,
    )


@dataclass(frozen=True, slots=True)
class ModelParams:
    """The whole parameter file: integrator, PAPAc and the simulated human."""

    dt: float = param(
        0.001, "s", "ours: fixed step; above 20 ms the integration is not stable", "(0, 0.02]", "integrator step"
    )
    agent: HandModelParams = field(default_factory=HandModelParams)
    human: HandModelParams = field(default_factory=_human_default)

    def __post_init__(self) -> None:
        check_params(self)
