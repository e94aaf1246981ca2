"""The viewer commands where there is no screen (as on CI): `covnav view` and `covnav demo --view`
refuse with a message that says why and what to do, before anything starts; the web viewer is
served on loopback only; a viewer that exits at start is reported with its own message."""

from __future__ import annotations

import pytest

from common import viewer
from common.cli import main


@pytest.fixture
def no_screen(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")


def test_without_a_screen_covnav_view_says_so_and_points_to_the_web_viewer(no_screen, capsys):
    assert main(["view"]) == 2
    err = capsys.readouterr().err
    assert "covnav view: no screen for the native viewer" in err and "--web" in err


def test_without_a_screen_demo_view_fails_before_any_service_starts(no_screen, capsys):
    # the tier guard (tests/conftest.py) would raise had the demo started a covnav process
    assert main(["demo", "--view", "--timeout", "5"]) == 1
    assert "covnav demo: no screen for the native viewer" in capsys.readouterr().err


def test_the_web_viewer_is_served_on_loopback_only(no_screen, tmp_path):
    rrd = tmp_path / "x.rrd"
    argv = viewer.command([str(rrd)], web=True)
    assert argv[0] == viewer.executable() and argv[-1] == str(rrd)
    assert argv[argv.index("--bind") + 1] == "127.0.0.1"
    assert "--web-viewer" in argv and argv[argv.index("--web-viewer-port") + 1] == "9090"


def test_a_missing_recording_is_refused(capsys):
    with pytest.raises(SystemExit) as exited:
        main(["view", "no/such.rrd"])
    assert exited.value.code == 2 and "no such file" in capsys.readouterr().err


def test_a_viewer_that_exits_at_start_is_reported_with_its_message(monkeypatch):
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.setenv("DISPLAY", ":1999")  # no such X server: the real viewer binds, then exits
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(viewer.ViewerError, match="the viewer exited with status"):
        viewer.spawn()
