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
