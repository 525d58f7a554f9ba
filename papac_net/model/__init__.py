"""The pure core: PAPAc's behavioural and affordance dynamics.  Math only, no I/O.

- ``heading``: eq 6.  ``speed``: eq 7 and the obstacle slowing.  ``decision``: eqs 8-10.
- ``avoid``: eq 6's obstacle term on a moving hand, never zero dead ahead; ``margin``: a cap
  on eq 7's speed that keeps a separation (both only with a motion bridge in the loop).
- ``keepout``: going round an arm's own base.
- ``agent``: one hand (sub-goals, pass release, the fixed-step integrator).
- ``human``: the simulated human co-actor.  ``params``: every parameter, typed.
"""

from papac_net.model.agent import Disc, Goal, HandAgent, Perception, Seat, SubMovement
from papac_net.model.decision import ALPHA_C
from papac_net.model.human import SimulatedHuman
from papac_net.model.params import HandModelParams, ModelParams

__all__ = [
    "ALPHA_C",
    "Disc",
    "Goal",
    "HandAgent",
    "HandModelParams",
    "ModelParams",
    "Perception",
    "Seat",
    "SimulatedHuman",
    "SubMovement",
]
