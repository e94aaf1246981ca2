"""Process replay tier: each service core is fed a short log of a real run
(``tests/data/replay/<service>.mcap``, cut from a recorded indoor mission with ``covnav log cut``)
and must reproduce the reference outputs committed beside it (``<service>.ref.mcap``) exactly.
A change to a core that changes what it publishes fails here, with the first difference named;
if the change is meant, ``pytest tests/replay --update-refs`` rewrites the references and prints
the diff for the reviewer. See tests/data/replay/README.md for how the logs were made."""

from __future__ import annotations

from pathlib import Path

import pytest

from common import cores
from common.logtools import records_of, replay_service, write_outputs
from common.mcaplog import process_records
from common.process_replay import diff

DATA = Path(__file__).resolve().parents[1] / "data" / "replay"
TIERED = sorted(p.stem for p in DATA.glob("*.mcap") if not p.stem.endswith(".ref"))
MAX_LOG_BYTES = 2 * 1024 * 1024


def test_every_service_with_a_core_has_a_replay_log():
    assert TIERED, "no replay logs"
    assert set(TIERED) == set(cores.SERVICES), (
        f"replay logs for {TIERED}, cores for {sorted(cores.SERVICES)}: cut a log for each "
        "(tests/data/replay/README.md)")


@pytest.mark.parametrize("service", TIERED)
def test_replay_reproduces_the_reference(service, update_refs, capsys):
    log, ref = DATA / f"{service}.mcap", DATA / f"{service}.ref.mcap"
    assert log.stat().st_size <= MAX_LOG_BYTES, f"{log.name} is over 2 MB"
    result, _logged, keys = replay_service(log, service)
    assert result.outputs, f"{service} gave no output on its log"
    if update_refs or not ref.exists():
        before = records_of(process_records(ref), keys) if ref.exists() else []
        write_outputs(ref, result.outputs)
        with capsys.disabled():
            print(f"\n{service}: references rewritten ({ref.name})\n"
                  f"{diff(before, result.outputs, keys=keys).report()}")
        if not update_refs:
            pytest.fail(f"{ref.name} did not exist: written now, review and commit it")
        return
    report = diff(records_of(process_records(ref), keys), result.outputs, keys=keys)
    assert report.ok, f"{service} no longer reproduces its reference:\n{report.report()}"


def test_a_changed_core_fails_the_replay():
    """The tier catches regressions: the local planner with another planner differs."""
    log, ref = DATA / "local_planner.mcap", DATA / "local_planner.ref.mcap"
    result, _logged, keys = replay_service(log, "local_planner", ["--planner", "pure_pursuit"])
    report = diff(records_of(process_records(ref), keys), result.outputs, keys=keys)
    assert not report.ok
    assert "cmd_vel" in report.report() and "first difference" in report.report()
