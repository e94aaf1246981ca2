"""Every option of every covnav command has a --help text: `--help` is how users find them."""

import argparse
import dataclasses
import importlib

import pytest

import common.service
from common.cli import BENCHES, SERVICES, main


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


class _Parsed(Exception):
    """Raised instead of parsing: the parser a command built is all the test needs."""


def _parsers(argv: list[str], monkeypatch) -> list[argparse.ArgumentParser]:
    """The parser ``covnav <argv>`` builds, and every subcommand parser below it."""
    captured: list[argparse.ArgumentParser] = []

    def capture(self, args=None, namespace=None):
        captured.append(self)
        raise _Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", capture)
    with pytest.raises(_Parsed):
        main(argv)
    found, stack = [], list(captured)
    while stack:
        parser = stack.pop()
        found.append(parser)
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
    return found


COMMANDS = [["demo"], ["up"], ["plan"], ["mission"], *(["bench", b] for b in BENCHES),
            *(["run", s] for s in SERVICES)]


@pytest.mark.parametrize("argv", COMMANDS, ids=" ".join)
def test_every_option_of_every_command_has_help_text(argv, monkeypatch):
    bare = [f"{parser.prog} {'/'.join(action.option_strings) or action.dest}"
            for parser in _parsers(argv, monkeypatch) for action in parser._actions
            if not action.help and not isinstance(action, argparse._HelpAction)]
    assert bare == [], f"options without --help text: {bare}"
