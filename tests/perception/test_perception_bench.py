"""The perception benchmark writes its figures where README says (docs/results_perception.md)."""

from bench import perception as bench


def test_bench_writes_one_row_per_cloud_size_with_the_total(tmp_path, capsys):
    out = tmp_path / "results_perception.md"
    bench.main(["--repeats", "2", "--out", str(out)])
    text = out.read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ") and "pts)" in line]
    assert len(rows) == len(bench.SIZES)
    assert "TOTAL process()" in text and "load average" in text
    totals = [float(row.rstrip(" |").rsplit("|", 1)[1]) for row in rows]
    assert all(t > 0 for t in totals)
    assert "64 x 1024" in capsys.readouterr().out
