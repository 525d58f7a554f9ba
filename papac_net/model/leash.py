"""Following the real hand: a cap on eq 7's target speed from how far the model runs ahead.

With a motion bridge in the loop, the real hand (an arm) follows the model's hand within
its own limits.  A model that speeds up faster than the arm can runs ahead of it; the node
re-anchors it once it is 15 cm ahead (agent_node), resetting its speed to the arm's, and it
lunges again: a saw-tooth of setpoints 15 cm ahead that the arm chases along a path it
has to remember.  Here the model is kept on a leash instead:

    v* <= v_real + max(leash - lag, 0) / leash_time

with lag the distance from the model's hand to the real hand (m) and v_real the real
hand's speed (m/s).  Close to the real hand the model may be ``leash / leash_time``
faster than it; at the leash it goes no faster than the real hand, so the lag settles
below the leash and the arm is given setpoints near where it is.
"""

from __future__ import annotations


def leash_cap(lag: float, real_speed: float, leash: float, leash_time: float) -> float:
    """Largest target speed (m/s) for a model hand ``lag`` m ahead of a real hand moving at
    ``real_speed`` m/s, with the leash ``leash`` m and its time constant ``leash_time`` s."""
    room = leash - lag
    return real_speed + (room / leash_time if room > 0.0 else 0.0)
