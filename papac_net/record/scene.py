"""The table as a ``foxglove.SceneUpdate`` (pure: layout and latest state in, a JSON-able
dict out).

Frame ``table`` is the contract's table frame (m): x along the length, y across, z up
from the table top.  The table is a cube under z = 0, the targets flat cylinders
(the current trial's one opaque, the others faint), the disc a cylinder and each hand
a sphere.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from papac_net.task.layout import Layout

FRAME = "table"
TABLE_THICKNESS_M = 0.02
HAND_DIAMETER_M = 0.06
DISC_HEIGHT_M = 0.01

#: RGBA of the layout's colour names (Foxglove wants 0..1).
COLOURS: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.1, 0.1),
    "yellow": (0.95, 0.85, 0.1),
    "green": (0.1, 0.7, 0.2),
    "blue": (0.1, 0.3, 0.9),
    "purple": (0.6, 0.2, 0.8),
}
_HAND_COLOURS = ((0.95, 0.5, 0.1), (0.2, 0.6, 0.95))  # agent, co-actor
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def _time(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _pose(x: float, y: float, z: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": _IDENTITY}


def _colour(rgb: Sequence[float], a: float = 1.0) -> dict[str, float]:
    return {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": a}


def _entity(t_ns: int, id: str, **prims: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {
        "timestamp": _time(t_ns),
        "frame_id": FRAME,
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for name in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        out[name] = prims.get(name, [])
    return out


def scene_update(
    layout: Layout,
    t_ns: int,
    *,
    target: int | None = None,
    disc: Sequence[float] | None = None,
    holder: str | None = None,
    agent_hands: Mapping[str, Sequence[float]] | None = None,
    coactor_hands: Mapping[str, Sequence[float]] | None = None,
) -> dict[str, Any]:
    """One SceneUpdate: table, targets, disc (``disc`` [x, y, z] m, None when off the
    table) and hands (id -> [x, y, z] m; agents' hands orange, co-actors' blue).
    ``target``: the current trial's target index (drawn opaque)."""
    w = layout.width
    table = _entity(
        t_ns,
        "table",
        cubes=[
            {
                "pose": _pose(0.0, w / 2, -TABLE_THICKNESS_M / 2),
                "size": {"x": layout.length, "y": w, "z": TABLE_THICKNESS_M},
                "color": _colour((0.55, 0.42, 0.3)),
            }
        ],
    )
    cylinders = []
    for i, (y, name) in enumerate(zip(layout.target_y, layout.target_colours, strict=True)):
        d = 2 * layout.target_radius
        cylinders.append(
            {
                "pose": _pose(layout.target_x, y, 0.001),
                "size": {"x": d, "y": d, "z": 0.002},
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": _colour(COLOURS.get(name, (0.5, 0.5, 0.5)), 1.0 if i == target else 0.35),
            }
        )
    entities = [table, _entity(t_ns, "targets", cylinders=cylinders)]
    if disc is not None:
        d = 2 * layout.disc_radius
        entities.append(
            _entity(
                t_ns,
                "disc",
                cylinders=[
                    {
                        "pose": _pose(disc[0], disc[1], disc[2] + DISC_HEIGHT_M / 2),
                        "size": {"x": d, "y": d, "z": DISC_HEIGHT_M},
                        "bottom_scale": 1.0,
                        "top_scale": 1.0,
                        "color": _colour((0.9, 0.9, 0.9) if holder is None else (1.0, 1.0, 0.6)),
                    }
                ],
            )
        )
    hands = [(a, p, _HAND_COLOURS[0]) for a, p in sorted((agent_hands or {}).items())]
    hands += [(a, p, _HAND_COLOURS[1]) for a, p in sorted((coactor_hands or {}).items())]
    for actor, p, rgb in hands:
        entities.append(
            _entity(
                t_ns,
                f"hand/{actor}",
                spheres=[
                    {
                        "pose": _pose(p[0], p[1], p[2] + HAND_DIAMETER_M / 2),
                        "size": {"x": HAND_DIAMETER_M, "y": HAND_DIAMETER_M, "z": HAND_DIAMETER_M},
                        "color": _colour(rgb),
                    }
                ],
                texts=[
                    {
                        "pose": _pose(p[0], p[1], p[2] + 1.5 * HAND_DIAMETER_M),
                        "billboard": True,
                        "font_size": 14.0,
                        "scale_invariant": True,
                        "color": _colour((1.0, 1.0, 1.0)),
                        "text": actor,
                    }
                ],
            )
        )
    return {"deletions": [], "entities": entities}


def log_message(t_ns: int, name: str, message: str, level: int = 2) -> dict[str, Any]:
    """A ``foxglove.Log`` (level 2 info, 3 warning)."""
    return {"timestamp": _time(t_ns), "level": level, "message": message, "name": name, "file": "", "line": 0}
