"""The networked bus (#21): deploy/zenoh/router.json5 over mTLS, with the test CA that
deploy/zenoh/make_test_ca.sh makes, obeys only the identities its access control allows.

One router session listens on a loopback TLS port chosen here; each identity joins it as a client
the way a service does (``zenoh_config`` with ``COVNAV_ZENOH_CONFIG`` = the script's
``<identity>.json5``). A forbidden message is sent before the allowed one and checked absent
after the allowed one has arrived and ``SETTLE_S`` more.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from common.bus import BusConfig, zenoh_config
from common.keys import key

pytestmark = pytest.mark.e2e

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"
ROBOT = "r1"
SETTLE_S = 0.5
ARRIVE_S = 5.0


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``ca/``: the CA the router trusts; ``rogue/``: another CA's certificates, same names."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: make_test_ca.sh cannot make the test CA")
    root = tmp_path_factory.mktemp("certs")
    for name in ("ca", "rogue"):
        subprocess.run([str(DEPLOY / "make_test_ca.sh"), str(root / name)], check=True,
                       capture_output=True, timeout=60)
    return root


@pytest.fixture(scope="module")
def port(certs: Path) -> Iterator[int]:
    """The shipped router config on a free loopback port, with the test CA's paths."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    conf = zenoh.Config.from_file(str(DEPLOY / "router.json5"))
    conf.insert_json5("listen/endpoints", json.dumps([f"tls/127.0.0.1:{free}"]))
    for option, file in (("root_ca_certificate", "ca.pem"), ("listen_certificate", "router.pem"),
                         ("listen_private_key", "router-key.pem")):
        conf.insert_json5(f"transport/link/tls/{option}", json.dumps(str(certs / "ca" / file)))
    with zenoh.open(conf):
        yield free


def join(certs: Path, port: int, identity: str, *, ca: str = "ca",
         scheme: str = "tls") -> zenoh.Session:
    """A client session as a service opens it: COVNAV_ZENOH_CONFIG=<ca>/<identity>.json5."""
    bus = BusConfig(robot=ROBOT, mode="client", connect=(f"{scheme}/localhost:{port}",),
                    listen=(), config_file=str(certs / ca / f"{identity}.json5"))
    return zenoh.open(zenoh_config(bus))


class Inbox:
    """Payloads a subscriber received, waited for by content."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.items: list[bytes] = []

    def put(self, sample: zenoh.Sample) -> None:
        with self._cond:
            self.items.append(sample.payload.to_bytes())
            self._cond.notify_all()

    def wait_for(self, payload: bytes) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: payload in self.items, timeout=ARRIVE_S)


@pytest.mark.parametrize(("name", "reader", "writer", "intruders"), [
    ("cmd_vel", "sim", "local_planner", ("perception", "operator", "executive")),
    ("goal", "local_planner", "executive", ("operator", "perception")),
])
def test_only_the_owner_publishes(certs: Path, port: int, name: str, reader: str, writer: str,
                                  intruders: tuple[str, ...]) -> None:
    expr = key(name).expr(ROBOT)
    inbox = Inbox()
    sessions = [join(certs, port, who) for who in (reader, writer, *intruders)]
    try:
        sessions[0].declare_subscriber(expr, inbox.put)
        time.sleep(SETTLE_S)  # the subscription reaches the router
        for who, session in zip(intruders, sessions[2:], strict=True):
            session.put(expr, f"from {who}".encode())
        sessions[1].put(expr, f"from {writer}".encode())
        assert inbox.wait_for(f"from {writer}".encode()), f"{writer}'s {name} never arrived"
        time.sleep(SETTLE_S)
        assert inbox.items == [f"from {writer}".encode()]
    finally:
        for session in sessions:
            session.close()


@pytest.mark.parametrize(("name", "server", "askers", "intruders"), [
    ("mission", "executive", ("operator",), ("perception", "local_planner", "coverage_tracker")),
    ("coverage_cmd", "coverage_tracker", ("operator", "executive"), ("perception", "sim")),
])
def test_only_authorised_identities_ask(certs: Path, port: int, name: str, server: str,
                                        askers: tuple[str, ...],
                                        intruders: tuple[str, ...]) -> None:
    expr = key(name).expr(ROBOT)
    asked: list[bytes] = []

    def answer(query: zenoh.Query) -> None:
        request = query.payload.to_bytes() if query.payload is not None else b""
        asked.append(request)
        query.reply(query.key_expr, b"ack " + request)

    sessions = {who: join(certs, port, who) for who in (server, *askers, *intruders)}
    try:
        sessions[server].declare_queryable(expr, answer)
        time.sleep(SETTLE_S)
        replies = {who: [r.ok.payload.to_bytes() for r in
                         sessions[who].get(expr, payload=who.encode(), timeout=2.0)
                         if r.ok is not None]
                   for who in (*intruders, *askers)}
        assert replies == {**{who: [] for who in intruders},
                           **{who: [b"ack " + who.encode()] for who in askers}}
        assert sorted(asked) == sorted(who.encode() for who in askers)
    finally:
        for session in sessions.values():
            session.close()


def test_only_the_owner_serves(certs: Path, port: int) -> None:
    """A queryable declared by the wrong identity is never asked."""
    expr = key("coverage_plan").expr(ROBOT)
    sessions = {who: join(certs, port, who) for who in ("cpp_planner", "perception", "executive")}
    try:
        for who in ("perception", "cpp_planner"):
            sessions[who].declare_queryable(
                expr, lambda q, who=who: q.reply(q.key_expr, who.encode()))
        time.sleep(SETTLE_S)
        replies = [r.ok.payload.to_bytes() for r in sessions["executive"].get(expr, timeout=2.0)
                   if r.ok is not None]
        assert replies == [b"cpp_planner"]
    finally:
        for session in sessions.values():
            session.close()


@pytest.mark.parametrize("attempt", ["no certificate", "another CA's certificate", "plain tcp"])
def test_no_valid_certificate_no_session(certs: Path, port: int, tmp_path: Path,
                                         attempt: str) -> None:
    """Without a client certificate, with one from another CA (named like a trusted service), or
    over plain TCP, the router refuses the link: the session does not open at all."""
    no_cert = tmp_path / "no_cert.json5"
    no_cert.write_text(json.dumps({"transport": {"link": {"tls": {
        "root_ca_certificate": str(certs / "ca" / "ca.pem")}}}}))
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        if attempt == "no certificate":
            session = zenoh.open(zenoh_config(BusConfig(
                mode="client", connect=(f"tls/localhost:{port}",), listen=(),
                config_file=str(no_cert))))
        elif attempt == "another CA's certificate":
            session = join(certs, port, "local_planner", ca="rogue")
        else:
            session = join(certs, port, "local_planner", scheme="tcp")
        session.close()


def test_only_the_owner_announces(certs: Path, port: int) -> None:
    """A service's liveliness token ("alive") is its own: another identity cannot fake it."""
    alive = f"covnav/{ROBOT}/alive/"
    sessions = {who: join(certs, port, who) for who in ("local_planner", "perception", "operator")}
    try:
        tokens = [sessions["local_planner"].liveliness().declare_token(alive + "local_planner"),
                  sessions["perception"].liveliness().declare_token(alive + "executive")]
        time.sleep(SETTLE_S)
        seen = sorted(str(r.ok.key_expr) for r in
                      sessions["operator"].liveliness().get(alive + "*", timeout=1.0)
                      if r.ok is not None)
        assert seen == [alive + "local_planner"]
        for token in tokens:
            token.undeclare()
    finally:
        for session in sessions.values():
            session.close()
