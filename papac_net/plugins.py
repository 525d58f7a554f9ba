"""What papac_net finds at run time instead of importing: entry points.

papac_net (the model, the wire, the task, the nodes and the command line) never imports
``bridges/`` or a lab's own package.  They declare themselves in their package metadata
(``[project.entry-points]`` in pyproject.toml), and papac_net looks them up by group:

- ``papac.commands``: a module with ``add_args(parser)`` and ``run(args) -> int``; the
  entry point's name is the ``papac`` subcommand (``tracker-bridge``, ``motion-bridge``).
- ``papac.parameters``: a callable returning ``(heading, params)``, a parameter
  dataclass documented in docs/parameters.md under that heading.
- ``papac.benches``: a callable returning one JSON-able dict (``papac bench NAME``).
- ``papac.watches``: a module with ``CommandWatch(table, config_path, port)`` and
  ``bridge_summary(run_dir, watch)``: the demo's independent check of a bridge's output.
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points
from typing import Any


class PluginError(LookupError):
    """No plug-in of that name in that group; the message lists the ones there are."""


def _group(group: str) -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=group)}


def names(group: str) -> list[str]:
    """The names registered in ``group``, sorted."""
    return sorted(_group(group))


def load(group: str, name: str) -> Any:
    """The object entry point ``name`` of ``group`` points at (imported now)."""
    eps = _group(group)
    if name not in eps:
        have = ", ".join(sorted(eps)) or "none"
        raise PluginError(f"no {group} plug-in {name!r} (installed: {have}); is its package installed?")
    return eps[name].load()
