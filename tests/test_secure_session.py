"""papac_net.wire.session with secure configs: certificate paths next to the config,
missing files refused by name, tls/ endpoints held to the loopback rule."""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from papac_net.secure import cli as certs_cli
from papac_net.secure.certs import NodeId
from papac_net.wire.session import ZenohConfigError, build_config


def _issue(out: Path) -> None:
    certs_cli.issue_all(out, [NodeId("agent", "papac")], "t1", 17448, [])


def test_certificate_paths_are_the_config_files_neighbours(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "certs"
    _issue(out)
    # Copied elsewhere as the four files a node needs, opened from another folder.
    host = tmp_path / "agent-host"
    host.mkdir()
    for name in ("agent-papac.json5", "agent-papac.pem", "agent-papac.key", "ca.pem"):
        shutil.copy2(out / name, host / name)
    monkeypatch.chdir(tmp_path)
    cfg = build_config(host / "agent-papac.json5")
    tls = json.loads(cfg.get_json("transport/link/tls"))
    assert tls["root_ca_certificate"] == str((host / "ca.pem").resolve())
    assert tls["connect_certificate"] == str((host / "agent-papac.pem").resolve())
    assert tls["connect_private_key"] == str((host / "agent-papac.key").resolve())
    assert json.loads(cfg.get_json("mode")) == "client"
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("listen/endpoints")) == []
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tls/127.0.0.1:17448"]


@pytest.mark.parametrize("missing", ["agent-papac.key", "agent-papac.pem", "ca.pem"])
def test_a_missing_certificate_file_is_named(tmp_path: Path, missing: str) -> None:
    out = tmp_path / "certs"
    _issue(out)
    os.unlink(out / missing)
    with pytest.raises(ZenohConfigError) as e:
        build_config(out / "agent-papac.json5")
    msg = str(e.value)
    assert "agent-papac.json5" in msg and missing in msg and "no such file" in msg and "\n" not in msg
    key = {"agent-papac.key": "connect_private_key", "agent-papac.pem": "connect_certificate"}.get(
        missing, "root_ca_certificate"
    )
    assert f"transport/link/tls/{key}" in msg


def test_a_tls_endpoint_without_a_ca_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "bare.json5"
    path.write_text(json.dumps({"mode": "client", "connect": {"endpoints": ["tls/127.0.0.1:7447"]}}))
    with pytest.raises(ZenohConfigError, match="root_ca_certificate"):
        build_config(path)


def test_a_tls_endpoint_off_loopback_is_warned_about(tmp_path: Path, caplog) -> None:
    out = tmp_path / "certs"
    _issue(out)
    with caplog.at_level(logging.WARNING, logger="papac_net.wire.session"):
        build_config(out / "agent-papac.json5")
        assert not caplog.records
        build_config(out / "agent-papac.json5", connect=["tls/192.0.2.7:7447"])
    assert any("tls/192.0.2.7:7447 is not loopback" in r.getMessage() for r in caplog.records)


def test_the_command_line_says_which_file_is_missing(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    os.unlink(out / "agent-papac.key")
    r = subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "ctl", "pause", "--zenoh-config", str(out / "agent-papac.json5")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode != 0 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "connect_private_key" in lines[0] and "no such file" in lines[0], r.stderr
