"""Every `covnav run <service>` and `covnav bench <name>` answers --help (the CLI wiring holds)."""

import pytest

from common.cli import BENCHES, SERVICES, main


@pytest.mark.parametrize("argv", [["run", s, "--help"] for s in SERVICES]
                         + [["bench", b, "--help"] for b in BENCHES]
                         + [["demo", "--help"], ["up", "--help"], ["plan", "--help"]])
def test_help_exits_cleanly(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    assert "usage" in capsys.readouterr().out.lower()


def test_unknown_service_is_a_usage_error(capsys):
    assert main(["run", "teleporter"]) == 2
    assert "usage: covnav run" in capsys.readouterr().err


def test_demo_region_takes_a_box_or_a_polygon():
    from common.cli import _region_arg
    assert _region_arg("1,2 3,4") == ((1.0, 2.0), (3.0, 2.0), (3.0, 4.0), (1.0, 4.0))
    assert _region_arg("0,0;4,0;2,3") == ((0.0, 0.0), (4.0, 0.0), (2.0, 3.0))


@pytest.mark.parametrize("text", ["1,2", "1,2 3", "a,b c,d", "nan,0 1,1", "1,2,3 4,5"])
def test_demo_region_rejects_what_is_not_a_region(text, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--region", text])
    assert exit_info.value.code == 2
    assert "--region" in capsys.readouterr().err


def test_polygon_mask_fills_the_cells_inside():
    import numpy as np

    from common.grid import GridSpec, polygon_mask
    spec = GridSpec(0.1, 0.0, 0.0, 50, 40)  # 5 m × 4 m
    mask = polygon_mask(spec, [(1.0, 1.0), (3.0, 1.0), (3.0, 2.0), (1.0, 2.0)])
    assert abs(mask.sum() * 0.01 - 2.0) < 0.35  # 2 m², up to one cell row/column more
    x, y = spec.cell_to_world(*np.nonzero(mask))
    assert x.min() > 0.9 and x.max() < 3.1 and y.min() > 0.9 and y.max() < 2.1
    with pytest.raises(ValueError):
        polygon_mask(spec, [(0.0, 0.0), (1.0, 1.0)])
