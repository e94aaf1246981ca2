"""The runner's pure loop (``common.runner.Loop``): input staleness flags, pacing by sim time,
queued and latest-value inputs, queries answered by the core, and outputs checked against the
spec; and ``LiveLoop`` answering a query outside its input lock (on a fake node)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from common import messages as m
from common.runner import Input, Inputs, LiveLoop, Loop, Out, Spec


def pose(stamp_s: float, *, valid: bool = True) -> m.PoseEstimate:
    return m.PoseEstimate(stamp=stamp_s, covariance=np.eye(3), valid=valid)


def cloud(stamp_s: float, *, valid: bool = True) -> m.Cloud2D:
    return m.Cloud2D(stamp=stamp_s, points=np.zeros((0, 2), np.float32), valid=valid)


class Recorder:
    """A core that notes what each step saw and publishes one command per step."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec
        self.seen: list[Inputs] = []

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        self.seen.append(inputs)
        return [("cmd_vel", m.CmdVel(stamp=now_s))]

    def handle(self, name: str, request: m.Message, now_s: float) -> m.Message:
        return m.Reply(stamp=now_s, code="OK", message=f"{len(self.seen)} steps")

    def invalid(self, name: str, reason: str) -> m.Message:
        return m.Reply(stamp=0.0, code="INVALID_REQUEST", message=reason)


def spec(**kw) -> Spec:
    base = {"inputs": (Input("pose"), Input("cloud2d", max_age_s=0.5), Input("goal", queue=4)),
            "trigger": "pose", "outputs": ("cmd_vel",)}
    return Spec(**{**base, **kw})


def test_staleness_flags_follow_age_and_validity():
    core = Recorder(spec())
    loop = Loop(core)
    loop.offer("cloud2d", cloud(1.0))
    loop.offer("pose", pose(1.2))
    loop.tick()
    seen = core.seen[-1]
    assert seen.fresh("cloud2d") and seen.ok("cloud2d")
    assert seen.age_s("cloud2d") == pytest.approx(0.2)
    assert not seen.fresh("goal") and seen.age_s("goal") == float("inf")  # never arrived
    loop.offer("pose", pose(1.6))
    loop.tick()
    assert not core.seen[-1].fresh("cloud2d")  # 0.6 s old, limit 0.5 s
    assert core.seen[-1].latest("cloud2d") is not None  # still there, flagged stale
    loop.offer("cloud2d", cloud(1.6, valid=False))
    loop.offer("pose", pose(1.7))
    loop.tick()
    assert core.seen[-1].fresh("cloud2d") and not core.seen[-1].ok("cloud2d")


def test_registry_rate_sets_the_default_age_limit():
    # pose is registered at 50 Hz: stale after STALE_PERIODS periods (0.1 s); goals are events
    assert Input("pose").age_limit_s() == pytest.approx(0.1)
    assert Input("goal").age_limit_s() == float("inf")
    assert Input("cloud2d", max_age_s=0).age_limit_s() == float("inf")


def test_a_sample_from_the_future_of_now_is_not_fresh():
    core = Recorder(spec())
    loop = Loop(core)
    loop.offer("cloud2d", cloud(50.0))  # a run whose time went back, or a bad stamp
    loop.offer("pose", pose(1.0))
    loop.tick()
    assert not core.seen[-1].fresh("cloud2d")


def test_pacing_by_sim_time_steps_at_the_rate_not_at_every_sample():
    core = Recorder(spec(rate_hz=10.0))
    loop = Loop(core)
    steps = []
    for i in range(50):  # 50 Hz poses for 1 s of sim time
        loop.offer("pose", pose(i * 0.02))
        out = loop.tick()
        if out is not None:
            steps.append(out[0][1].stamp)
    # due at most once per 0.1 s from the stamp that was last due: every 5th or 6th sample (float stamps)
    assert len(steps) == 10
    assert np.all((np.diff(steps) > 0.099) & (np.diff(steps) < 0.121))


def test_pacing_reanchors_when_time_goes_back():
    core = Recorder(spec(rate_hz=10.0))
    loop = Loop(core)
    for stamp in (100.0, 100.1, 0.0, 0.1):  # the sim restarted at 0
        loop.offer("pose", pose(stamp))
        assert loop.tick() is not None


def test_no_step_without_a_new_trigger_sample():
    core = Recorder(spec())
    loop = Loop(core)
    loop.offer("cloud2d", cloud(1.0))
    assert loop.tick() is None
    loop.offer("pose", pose(1.0))
    assert loop.tick() is not None
    assert loop.tick() is None  # nothing new since
    assert len(core.seen) == 1


def test_queued_input_delivers_every_sample_latest_only_the_newest():
    core = Recorder(spec())
    loop = Loop(core)
    goals = [m.Goal(stamp=1.0, goal_id=f"g{i}", x_m=i) for i in range(6)]
    for goal in goals:
        loop.offer("goal", goal)
    loop.offer("cloud2d", cloud(0.9))
    loop.offer("cloud2d", cloud(1.0))
    loop.offer("pose", pose(1.0))
    loop.tick()
    seen = core.seen[-1]
    assert [g.goal_id for g in seen.new("goal")] == ["g2", "g3", "g4", "g5"]  # queue of 4
    assert loop.stats.overflows == {"goal": 2}
    assert [c.stamp for c in seen.new("cloud2d")] == [1.0]
    loop.offer("pose", pose(1.1))
    loop.tick()
    assert core.seen[-1].new("goal") == [] and core.seen[-1].latest("goal").goal_id == "g5"


def test_trigger_samples_replaced_before_a_step_are_counted_as_lag():
    loop = Loop(Recorder(spec()))
    for stamp in (1.0, 1.02, 1.04):
        loop.offer("pose", pose(stamp))
    out = loop.tick()
    assert out is not None and out[0][1].stamp == 1.04
    assert loop.stats.skipped_triggers == 2


def test_queries_are_answered_by_the_core_with_the_latest_time():
    loop = Loop(Recorder(spec(serves=("obstacles",))))
    loop.offer("pose", pose(3.0))
    loop.tick()
    reply = loop.answer("obstacles", m.ObstacleRequest(stamp=0.0, action="list"))
    assert isinstance(reply, m.Reply) and reply.stamp == 3.0 and reply.message == "1 steps"
    assert loop.invalid("obstacles", "bad").code == "INVALID_REQUEST"
    with pytest.raises(KeyError):
        loop.answer("mission", m.MissionCommand(stamp=0.0, command="status"))


def test_a_serving_core_must_answer_invalid_requests_too():
    class Mute:
        spec = Spec(inputs=(Input("pose"),), trigger="pose", serves=("obstacles",))

        def step(self, now_s, inputs):
            return []

    with pytest.raises(TypeError, match="invalid"):
        Loop(Mute())


def test_outputs_outside_the_spec_or_of_the_wrong_type_are_refused():
    class Wrong(Recorder):
        def step(self, now_s, inputs):
            return [("goal_status", m.CmdVel(stamp=now_s))]

    loop = Loop(Wrong(spec(outputs=("cmd_vel",))))
    loop.offer("pose", pose(1.0))
    with pytest.raises(KeyError, match="not among its outputs"):
        loop.tick()
    loop = Loop(Wrong(spec(outputs=("goal_status",))))
    loop.offer("pose", pose(1.0))
    with pytest.raises(TypeError, match="GoalStatus"):
        loop.tick()


def test_spec_refuses_unknown_keys_and_a_trigger_it_does_not_read():
    with pytest.raises(KeyError):
        Spec(inputs=(Input("nope"),), trigger="nope")
    with pytest.raises(ValueError, match="trigger"):
        Spec(inputs=(Input("pose"),), trigger="clock")
    with pytest.raises(ValueError, match="queryable"):
        Spec(inputs=(Input("pose"),), trigger="pose", serves=("pose",))


def test_rejects_reported_by_the_core_reach_the_owner():
    class Picky(Recorder):
        def step(self, now_s, inputs):
            inputs.reject("goal", "outside the area")
            return []

    loop = Loop(Picky(spec()))
    loop.offer("pose", pose(1.0))
    loop.tick()
    assert loop.rejects == [("goal", "outside the area")]


def test_forget_drops_held_samples_after_a_time_restart():
    core = Recorder(spec(rate_hz=10.0))
    loop = Loop(core)
    loop.offer("cloud2d", cloud(90.0))
    loop.offer("pose", pose(100.0))
    loop.tick()
    loop.forget()
    loop.offer("pose", pose(0.0))
    loop.tick()
    assert core.seen[-1].latest("cloud2d") is None


def test_a_paced_core_is_late_only_when_it_misses_a_period():
    loop = Loop(Recorder(spec(rate_hz=10.0)))
    for stamp in (1.0, 1.02, 1.04, 1.1, 1.2):  # samples between steps: no lag
        loop.offer("pose", pose(stamp))
    loop.tick()
    for stamp in (1.1, 1.2, 1.3, 1.5):  # 1.3 -> 1.5: two periods
        loop.offer("pose", pose(stamp))
        loop.tick()
    assert loop.stats.late_steps == 1


class FakeNode:
    """Just enough of a Node for a LiveLoop: declarations are noted, nothing is sent."""

    service = "test"
    time_restarts = 0

    def subscribe(self, name, sink, accept=None):
        return sink

    def publisher(self, name):
        return None

    def queryable(self, name):
        return None


def test_a_query_is_answered_outside_the_input_lock():
    # a handler that waits on a request must not hold up the subscription callbacks (whose
    # thread may be the one the reply comes in on)
    class Asking(Recorder):
        def handle(self, name, request, now_s):
            sample = threading.Thread(target=live.offer, args=("pose", pose(now_s + 0.02)))
            sample.start()
            sample.join(timeout=2.0)
            return m.Reply(stamp=now_s, message="offered" if not sample.is_alive() else "blocked")

    live = LiveLoop(FakeNode(), Asking(spec(serves=("obstacles",))))  # type: ignore[arg-type]
    live.offer("pose", pose(1.0))
    reply = live._answer("obstacles", m.ObstacleRequest(stamp=0.0, action="list"))
    assert isinstance(reply, m.Reply) and reply.message == "offered" and reply.stamp == 1.0
    assert live.loop.now_s() == pytest.approx(1.02)


def test_a_core_without_a_trigger_serves_only():
    Spec(inputs=(), trigger=None, serves=("coverage_plan",))
    for bad in ({"inputs": (Input("pose"),)}, {"outputs": ("cmd_vel",)}, {"serves": ()},
                {"rate_hz": 10.0}):
        with pytest.raises(ValueError, match="serves only"):
            Spec(**{"inputs": (), "trigger": None, "serves": ("coverage_plan",), **bad})


def test_a_serve_only_loop_waits_on_its_queries_and_counts_answered_ones_as_steps():
    class Queries:
        def __init__(self, pending: int) -> None:
            self.pending, self.timeouts = pending, []

        def poll(self, handler, on_invalid, timeout_s=0.0):
            self.timeouts.append(timeout_s)
            answered, self.pending = self.pending, 0
            for _ in range(answered):
                handler(m.CoveragePlanRequest(stamp=2.0))
            return answered

    class Planner:
        spec = Spec(inputs=(), trigger=None, serves=("coverage_plan",))

        def step(self, now_s, inputs):
            raise AssertionError("a serve-only core is never stepped")

        def handle(self, name, request, now_s):
            return m.CoveragePlanReply(stamp=request.stamp, poses=np.zeros((0, 3)))

        def invalid(self, name, reason):
            return m.CoveragePlanReply(stamp=0.0, code="INVALID_REQUEST", message=reason,
                                       poses=np.zeros((0, 3)))

    node = FakeNode()
    queries = Queries(pending=0)
    node.queryable = lambda name: queries  # type: ignore[method-assign]
    live = LiveLoop(node, Planner())  # type: ignore[arg-type]
    assert live.step(0.25) is False and queries.timeouts == [0.25]  # waited, nothing came
    queries.pending = 2
    assert live.step(0.25) is True


def test_a_wake_input_steps_the_core_at_once_at_the_triggers_time():
    core = Recorder(spec(rate_hz=10.0, wakes=("cloud2d",)))
    loop = Loop(core)
    loop.offer("cloud2d", cloud(0.9))
    assert loop.tick() is None  # no time before the trigger's first sample
    loop.offer("pose", pose(1.0))
    assert loop.tick() is not None and len(core.seen) == 1  # the trigger, with the held cloud
    loop.offer("pose", pose(1.02))
    assert loop.tick() is None  # the trigger alone is paced by the rate
    loop.offer("cloud2d", cloud(1.02))
    out = loop.tick()  # a wake input steps whatever the rate, at the trigger's latest stamp
    assert out is not None and out[0][1].stamp == 1.02
    assert [c.stamp for c in core.seen[-1].new("cloud2d")] == [1.02]
    with pytest.raises(ValueError, match="wakes"):
        spec(wakes=("pose",))
