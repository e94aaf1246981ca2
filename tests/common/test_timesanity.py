"""Time sanity (issue #21): one future-stamped message or clock sample must not stop a loop; a
sim restart declared by a new clock epoch is time again at once."""

import math

import pytest

from common.timesanity import Every, SimTime, TimeSanityConfig

EPOCH = "run-a"


def running_clock(until_s: float = 10.0, epoch: str = EPOCH) -> SimTime:
    t = SimTime(TimeSanityConfig(max_ahead_s=1.0, confirm_clocks=5))
    for i in range(int(until_s * 50) + 1):
        assert t.on_clock(i * 0.02, epoch).accepted
    return t


def test_before_the_first_clock_nothing_can_be_judged():
    t = SimTime()
    assert t.now_s is None and t.check(1e12) is None


def test_message_ahead_of_the_clock_by_more_than_the_margin_is_dropped():
    t = running_clock(10.0)
    assert t.check(10.9) is None and t.check(3.0) is None and t.check(-5.0) is None
    reason = t.check(1e12)
    assert reason is not None and "ahead of the sim clock" in reason
    assert t.check(11.5) is not None


@pytest.mark.parametrize("bad_s", [1e12, 12.0, 9.0, -1.0, 0.0])
def test_a_clock_that_jumps_without_a_reset_is_refused_and_time_goes_on(bad_s):
    t = running_clock(10.0)
    verdict = t.on_clock(bad_s, EPOCH)
    assert not verdict.accepted and "without a reset" in verdict.reason
    assert t.now_s == pytest.approx(10.0)
    assert t.on_clock(10.02, EPOCH).accepted and t.now_s == pytest.approx(10.02)
    assert t.check(10.5) is None


def test_a_clock_sample_of_a_forged_epoch_far_from_zero_is_refused():
    t = running_clock(10.0)
    verdict = t.on_clock(1e12, "")
    assert not verdict.accepted and "does not jump ahead" in verdict.reason
    assert t.now_s == pytest.approx(10.0) and t.epoch == EPOCH


def test_a_declared_reset_restarts_time_at_once():
    t = running_clock(500.0)
    verdict = t.on_clock(0.02, "run-b")
    assert verdict.accepted and verdict.reset and "declared reset" in verdict.reason
    assert (t.now_s, t.epoch, t.restarts) == (0.02, "run-b", 1)
    assert t.check(0.5) is None
    assert t.check(500.0) is not None  # in flight from the old run: ahead of the new clock
    assert not t.on_clock(500.02, EPOCH).accepted  # the old run's last sample: not time any more
    assert t.on_clock(0.04, "run-b").accepted


def test_a_restarted_sim_heard_a_few_seconds_late_is_still_a_declared_reset():
    t = running_clock(500.0)
    verdict = t.on_clock(4.0, "run-b")
    assert verdict.accepted and verdict.reset and t.now_s == 4.0


def test_refused_samples_that_agree_re_anchor_time_after_confirm_clocks():
    t = running_clock(10.0)  # confirm_clocks = 5
    for i in range(4):
        assert not t.on_clock(20.0 + 0.02 * i, EPOCH).accepted  # e.g. a burst of lost samples
    verdict = t.on_clock(20.08, EPOCH)
    assert verdict.accepted and verdict.reset and "re-anchored" in verdict.reason
    assert t.now_s == pytest.approx(20.08)
    assert t.restarts == 0  # forward: lost samples, not a new run


def test_refused_samples_back_in_time_that_agree_are_a_restart():
    t = running_clock(10.0)
    for i in range(5):
        verdict = t.on_clock(0.02 * (i + 1), EPOCH)  # a clock source without epochs restarted
    assert verdict.accepted and verdict.reset and t.restarts == 1


def test_interleaved_good_samples_keep_a_stream_of_bad_ones_from_re_anchoring():
    t = running_clock(10.0)
    for i in range(50):
        assert not t.on_clock(1e12 + i * 0.02, EPOCH).accepted
        assert t.on_clock(10.0 + (i + 1) * 0.02, EPOCH).accepted
    assert t.now_s == pytest.approx(11.0) and t.restarts == 0


def test_config_is_validated():
    with pytest.raises(ValueError):
        TimeSanityConfig(max_ahead_s=0.0)
    with pytest.raises(ValueError):
        TimeSanityConfig(max_ahead_s=math.nan)
    with pytest.raises(ValueError):
        TimeSanityConfig(confirm_clocks=0)


def test_every_is_due_once_per_period():
    every = Every(0.1)
    due = [t for t in (0.0, 0.02, 0.08, 0.1, 0.15, 0.21, 0.25) if every.due(t)]
    assert due == [0.0, 0.1, 0.21]


def test_one_future_stamp_cannot_push_every_into_the_future():
    every = Every(0.05)
    assert every.due(10.0)
    assert every.due(1e12)  # admitted (e.g. before any clock): it runs once...
    assert every.due(10.05)  # ...and the next real stamp re-anchors the schedule
    assert not every.due(10.06) and every.due(10.11)


def test_every_follows_a_sim_restart_and_restart():
    every = Every(0.5)
    assert every.due(500.0)
    assert every.due(0.02) and not every.due(0.3) and every.due(0.52)
    every.restart()
    assert every.due(0.53)


def test_a_stream_ahead_of_a_lagging_clock_passes_on_its_own_sequence():
    t = running_clock(10.0)  # the clock this process heard lags: its thread was late
    assert t.check(10.9, "ground_truth") is None
    for k in range(1, 100):
        assert t.check(10.9 + 0.02 * k, "ground_truth") is None  # up to 12.9: 2.9 s ahead
    assert t.check(14.5, "odom") is not None  # another key has no sequence to lean on yet
    assert t.check(1e12, "ground_truth") is not None  # one jump in the stream is not continuity
    assert t.check(12.9, "ground_truth") is None


def test_a_bad_stamp_inside_the_margin_moves_the_sequence_only_until_the_next_good_one():
    t = running_clock(10.0)
    assert t.check(10.95, "pose") is None  # bad, but inside the margin
    assert t.check(10.02, "pose") is None  # the next good one is the sequence again
    assert t.check(11.5, "pose") is not None


def test_a_bad_clock_inside_the_margin_holds_time_for_confirm_clocks_samples_only():
    t = running_clock(10.0)  # confirm_clocks = 5
    assert t.on_clock(10.9, EPOCH).accepted  # bad, but inside the margin: it is the time
    held = [t.on_clock(10.0 + 0.02 * k, EPOCH).accepted for k in range(1, 6)]
    assert held == [False] * 4 + [True]  # re-anchored back: not a restart
    assert t.now_s == pytest.approx(10.1) and t.restarts == 0


def test_a_declared_reset_forgets_the_streams_of_the_old_run():
    t = running_clock(500.0)
    assert t.check(500.5, "pose") is None
    assert t.on_clock(0.02, "run-b").accepted
    assert t.check(500.54, "pose") is not None  # the old run's, still in flight


def test_a_restarted_sim_first_heard_past_the_margin_is_a_new_run_after_confirm_clocks():
    t = running_clock(14.0)  # confirm_clocks = 5, margin 1 s
    verdicts = [t.on_clock(30.0 + 0.02 * k, "run-b") for k in range(5)]
    assert [v.accepted for v in verdicts] == [False] * 4 + [True]
    assert t.epoch == "run-b" and t.restarts == 1 and "a new run" in verdicts[-1].reason
