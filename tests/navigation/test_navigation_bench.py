"""``covnav bench costmap`` runs end to end on small settings and writes its results file."""

from __future__ import annotations

from bench import costmap as bench
from common.cli import BENCHES


def test_the_bench_is_registered_and_writes_every_row(tmp_path, capsys):
    assert BENCHES["costmap"] == "bench.costmap"
    out = tmp_path / "results_costmap.md"
    assert bench.main(["--repeats", "1", "--beams", "360", "--pairs", "1",
                       "--results", str(out)]) == 0
    text = out.read_text()
    assert "covnav bench costmap --beams 360 --repeats 1 --pairs 1" in text and "load average" in text
    assert text.count("| update:") == 3 and text.count("| plan:") == 3
    assert "| plan: building" in capsys.readouterr().out
