"""The README's key table and the key registry (``common/keys.py``) say the same: every registered
key has one row, with its kind, message type and rate, and the table names no key the registry
lacks. (``docs/interfaces.md`` is generated from the registry; this README table is written by
hand, so this test is what keeps it honest.)"""

from __future__ import annotations

import re
from pathlib import Path

from common.keys import KEYS

README = Path(__file__).resolve().parents[2] / "README.md"
ROW = re.compile(r"^\| `(covnav/[^`]+)` \| (\w+) \| ([^|]*)\| ([^|]*)\|$")


def readme_rows() -> dict[str, tuple[str, str, str]]:
    rows = {}
    for line in README.read_text().splitlines():
        match = ROW.match(line.strip())
        if match and match.group(2) != "liveliness":
            template, kind, message, rate = (g.strip() for g in match.groups())
            assert template not in rows, f"README lists {template} twice"
            rows[template] = (kind, message, rate)
    return rows


def test_every_registered_key_has_its_readme_row():
    rows = readme_rows()
    missing = sorted(k.template for k in KEYS.values() if k.template not in rows)
    assert not missing, f"README's key table lacks {missing} (see common/keys.py)"
    unknown = sorted(set(rows) - {k.template for k in KEYS.values()})
    assert not unknown, f"README's key table lists keys the registry lacks: {unknown}"


def test_readme_rows_agree_with_the_registry():
    rows = readme_rows()
    for k in KEYS.values():
        kind, message, rate = rows[k.template]
        assert kind == k.kind, f"{k.template}: README says {kind}, the registry {k.kind}"
        assert message.split(" ")[0] == k.message.__name__, (
            f"{k.template}: README says {message}, the registry {k.message.__name__}")
        if k.reply is not None:
            assert f"→ {k.reply.__name__}" in message, f"{k.template}: reply {k.reply.__name__}"
        if k.kind == "queryable":
            assert rate == "", f"{k.template}: a queryable has no rate, README says {rate!r}"
        elif k.rate_hz == 0:
            assert rate.startswith("event"), f"{k.template}: sent on event, README says {rate!r}"
        else:
            assert re.search(rf"(?<![\d.]){k.rate_hz:g} Hz", rate), (
                f"{k.template}: the registry says {k.rate_hz:g} Hz, README {rate!r}")
