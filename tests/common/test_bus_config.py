"""COVNAV_ZENOH_CONFIG: a zenoh config file under the bus options, refused with a clear error when
missing, malformed or setting what the bus options own. No session is opened."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from common.bus import BusConfig, BusConfigError, bus_from_env, zenoh_config


def test_the_file_carries_tls_and_the_bus_options_win(tmp_path: Path) -> None:
    path = tmp_path / "local_planner.json5"
    path.write_text('// a comment: json5\n{ transport: { link: { tls: {'
                    ' root_ca_certificate: "ca.pem", enable_mtls: true } } } }')
    conf = zenoh_config(BusConfig(mode="client", connect=("tls/robot:7447",), listen=(),
                                  config_file=str(path)))
    assert json.loads(conf.get_json("transport/link/tls/root_ca_certificate")) == "ca.pem"
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tls/robot:7447"]


def test_env_names_the_file(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COVNAV_ZENOH_CONFIG", "/etc/covnav/executive.json5")
    assert bus_from_env().config_file == "/etc/covnav/executive.json5"
    monkeypatch.delenv("COVNAV_ZENOH_CONFIG")
    assert bus_from_env().config_file == ""


@pytest.mark.parametrize(("text", "error"), [
    (None, "no such file"),
    ("{ transport: { link: { tls: { root_ca_certificate: 3 } } }", "expected boolean"),
    ("{ not_a_zenoh_option: 1 }", "unknown field `not_a_zenoh_option`"),
    ('{ mode: "client", connect: { endpoints: ["tls/robot:7447"] } }',
     "sets mode, connect/endpoints: set them with COVNAV_ZENOH_MODE/CONNECT/LISTEN"),
])
def test_a_bad_file_is_refused(tmp_path: Path, text: str | None, error: str) -> None:
    path = tmp_path / "bus.json5"
    if text is not None:
        path.write_text(text)
    with pytest.raises(BusConfigError, match=f"(?s)zenoh config file {path}.*{error}"):
        zenoh_config(BusConfig(config_file=str(path)))


def test_json_is_json5(tmp_path: Path) -> None:
    path = tmp_path / "bus.json"
    path.write_text(json.dumps({"transport": {"link": {"tls": {"enable_mtls": True}}}}))
    conf = zenoh_config(BusConfig(config_file=str(path)))
    assert json.loads(conf.get_json("transport/link/tls/enable_mtls")) is True
