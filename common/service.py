"""Service lifecycle: config (dataclass defaults < env < CLI), logging, SIGTERM/SIGINT, the loop.

A service module calls ``run(NAME, Config, make_loop)``. ``make_loop(node, cfg)`` declares
everything up front and returns a ``step(timeout_s) -> bool`` function (or an object with such a
``step`` and an optional ``close()``, called on the way out); ``run`` calls it until a signal
arrives or ``--max-steps`` productive steps have run, then closes the session.

Env overrides: ``COVNAV_<SERVICE>_<FIELD>`` (e.g. ``COVNAV_SIM_SPEED=max``), the bus options
``COVNAV_ROBOT``, ``COVNAV_ZENOH_MODE``, ``COVNAV_ZENOH_CONNECT``, ``COVNAV_ZENOH_LISTEN``
(comma-separated endpoints), ``COVNAV_ZENOH_CONFIG`` (a zenoh config file, ``{service}`` replaced
by the service's name, so one value serves every service of ``covnav up``), and the time sanity
every service's Node applies to stamps, ``COVNAV_TIME_<FIELD>``
(``common.timesanity.TimeSanityConfig``).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import signal
import sys
import typing
from collections.abc import Callable
from typing import Any, TypeVar

from common import argtypes
from common.bus import BusConfig, BusConfigError, Node, bus_from_env, zenoh_config
from common.timesanity import TimeSanityConfig

C = TypeVar("C")

log = logging.getLogger("covnav.service")

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


def config_parser(service: str, config_cls: type, description: str) -> argparse.ArgumentParser:
    """An argparse parser with one option per config field, defaults taken from env or the class."""
    parser = argparse.ArgumentParser(prog=f"covnav run {service}", description=description,
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    env_errors: list[str] = []
    _add_options(parser, f"{service} options", f"COVNAV_{service.upper()}_", config_cls, env_errors)
    _add_options(parser, "time sanity", "COVNAV_TIME_", TimeSanityConfig, env_errors)
    env_bus = bus_from_env()
    bus = parser.add_argument_group(
        "bus (env COVNAV_ROBOT, COVNAV_ZENOH_MODE/CONNECT/LISTEN/GROUP/CONFIG)")
    bus.add_argument("--robot", default=env_bus.robot, help="robot id")
    bus.add_argument("--mode", default=env_bus.mode, choices=["peer", "client", "router"],
                     help="zenoh mode")
    bus.add_argument("--connect", default=",".join(env_bus.connect),
                     help="comma-separated endpoints to connect to, e.g. tcp/router:7447")
    bus.add_argument("--listen", default=",".join(env_bus.listen),
                     help="comma-separated endpoints to listen on")
    bus.add_argument("--group", default=env_bus.multicast_group,
                     help="multicast scouting group (peers only meet peers of the same group)")
    bus.add_argument("--zenoh-config", default=env_bus.config_file, metavar="FILE.json5",
                     help="zenoh config file the bus options are written over, e.g. this "
                     "service's TLS certificate for an access-controlled router (deploy/zenoh/); "
                     "{service} is replaced by the service's name")
    run = parser.add_argument_group("run")
    run.add_argument("--max-steps", type=argtypes.nonnegative_int, default=0,
                     help="stop after N loop steps (0 = run)")
    run.add_argument("--log-level", default=os.environ.get("COVNAV_LOG_LEVEL", "INFO").upper(),
                     type=str.upper, choices=LOG_LEVELS, help="log level (env COVNAV_LOG_LEVEL)")
    if env_errors:
        parser.error("; ".join(env_errors))
    return parser


def _add_options(parser: argparse.ArgumentParser, title: str, env_prefix: str,
                 config_cls: type, env_errors: list[str]) -> None:
    """One option per field of ``config_cls``, defaulted from ``<env_prefix><FIELD>`` or the
    class; an env value that does not parse goes to ``env_errors`` (reported as a usage error)."""
    hints = typing.get_type_hints(config_cls)
    group = parser.add_argument_group(f"{title} (env {env_prefix}<NAME>)")
    for f in dataclasses.fields(config_cls):
        env_name = f"{env_prefix}{f.name.upper()}"
        default = _field_default(f)
        if env_name in os.environ:
            try:
                default = _parse_value(os.environ[env_name], hints[f.name], env_name)
            except argparse.ArgumentTypeError as exc:
                env_errors.append(str(exc))
        help_text = f.metadata.get("help", "")
        flag = "--" + f.name.replace("_", "-")
        if hints[f.name] is bool:
            group.add_argument(flag, default=default, action=argparse.BooleanOptionalAction,
                               help=help_text)
        else:
            group.add_argument(flag, default=default, help=help_text,
                               type=_value_parser(hints[f.name]))


def _value_parser(hint: Any) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        return _parse_value(text, hint, "")  # argparse names the option
    return parse


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise TypeError(f"config field {f.name} needs a default")


def _parse_value(text: str, hint: Any, where: str) -> Any:
    try:
        if hint is bool:
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if hint is int:
            return int(text)
        if hint is float:
            return float(text)
        if typing.get_origin(hint) is tuple:
            return tuple(float(v) for v in text.split(",") if v.strip())
        return text
    except ValueError:
        name = getattr(hint, "__name__", str(hint))
        raise argparse.ArgumentTypeError(f"{where + ': ' if where else ''}cannot read {text!r} "
                                         f"as {name}") from None


class StopFlag:
    """Set by SIGTERM / SIGINT. The handler only assigns an attribute: it takes no lock, so a
    second signal arriving while the first is handled cannot deadlock it (a handler calling
    ``threading.Event.set`` can: the second call waits for the lock the first one holds)."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: object) -> None:
        self.requested = True

    @classmethod
    def install(cls) -> StopFlag:
        flag = cls()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, flag)
        return flag


def setup_logging(level: str, service: str) -> None:
    logging.basicConfig(level=level.upper(), stream=sys.stderr,
                        format=f"%(asctime)s %(levelname)-7s {service}: %(message)s",
                        datefmt="%H:%M:%S")


def parse_config(service: str, config_cls: Any, description: str,
                 argv: list[str] | None) -> tuple[C, BusConfig, argparse.Namespace]:
    parser = config_parser(service, config_cls, description)
    args = parser.parse_args(argv)
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(config_cls)}
    try:
        cfg = config_cls(**values)
        args.time = TimeSanityConfig(**{f.name: getattr(args, f.name)
                                        for f in dataclasses.fields(TimeSanityConfig)})
    except ValueError as exc:
        parser.error(str(exc))
    bus = bus_from_env(robot=args.robot, mode=args.mode, connect=args.connect,
                       listen=args.listen, group=args.group,
                       config=args.zenoh_config.replace("{service}", service))
    try:
        zenoh_config(bus)
    except BusConfigError as exc:
        parser.error(str(exc))
    return cfg, bus, args


def run(service: str, config_cls: Any, make_loop: Callable[[Node, Any], Any],
        argv: list[str] | None = None, description: str = "") -> int:
    """Parse config, open the session, run the loop until a signal or ``--max-steps``."""
    cfg: Any
    cfg, bus, args = parse_config(service, config_cls, description, argv)
    setup_logging(args.log_level, service)
    log.info("config %s", cfg)
    log.info("time sanity %s", args.time)
    stop = StopFlag.install()
    with Node(service, bus, announce=False, time=args.time) as node:
        loop = make_loop(node, cfg)
        node.announce()
        step = getattr(loop, "step", loop)
        steps = 0
        try:
            while not stop.requested:
                if step(0.1):
                    steps += 1
                    if args.max_steps and steps >= args.max_steps:
                        break
        finally:
            close = getattr(loop, "close", None)
            if close is not None:
                close()
        if node.drops.total:
            log.info("dropped payloads: %s", node.drops.counts)
    log.info("stopped after %d steps", steps)
    return 0
