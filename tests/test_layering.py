"""papac_net never imports bridges/: the bridges plug in through entry points."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from papac_net import plugins

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_papac_net_never_imports_bridges():
    offenders = {
        str(p.relative_to(ROOT)): sorted(m for m in _imports(p) if m.split(".")[0] == "bridges")
        for p in (ROOT / "papac_net").rglob("*.py")
    }
    assert {k: v for k, v in offenders.items() if v} == {}


def test_the_bridges_are_found_as_plug_ins():
    assert {"tracker-bridge", "motion-bridge"} <= set(plugins.names("papac.commands"))
    mod = plugins.load("papac.commands", "motion-bridge")
    assert callable(mod.add_args) and callable(mod.run)
    heading, params = plugins.load("papac.parameters", "motion")()
    assert heading.startswith("Motion bridge") and hasattr(params, "separation")
    assert callable(plugins.load("papac.benches", "loop"))
    with pytest.raises(plugins.PluginError, match="installed: .*motion-bridge"):
        plugins.load("papac.commands", "no-such-command")
