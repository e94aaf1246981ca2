"""Every service option has a --help text: `covnav run <service> --help` is how users find them."""

import dataclasses
import importlib

import pytest

import common.service
from common.cli import SERVICES


@pytest.mark.parametrize("service", SERVICES)
def test_every_option_of_every_service_has_help_text(service, monkeypatch):
    seen: list[type] = []
    real = common.service.config_parser

    def recording(name, config_cls, description):
        seen.append(config_cls)
        return real(name, config_cls, description)

    monkeypatch.setattr(common.service, "config_parser", recording)
    main = importlib.import_module(f"services.{service}.main").main
    with pytest.raises(SystemExit) as exited:
        main(["--help"])
    assert exited.value.code == 0 and len(seen) == 1
    bare = [f.name for f in dataclasses.fields(seen[0]) if not f.metadata.get("help")]
    assert bare == [], f"{service}: options without --help text: {bare}"
