"""Progress checker (0.5 m within 10 sim seconds) and the recovery round robin."""

import numpy as np
from local_planner_sim import move, room_points, to_base

from services.local_planner.motion import Reason, RobotState
from services.local_planner.progress import (
    GuardAction,
    ProgressChecker,
    ProgressConfig,
    ProgressGuard,
)

CFG = ProgressConfig()


def test_checker_triggers_after_ten_seconds_without_half_a_metre():
    checker = ProgressChecker(CFG)
    checker.reset(stamp_s=100.0, x_m=0.0, y_m=0.0)
    stuck_at = None
    for k in range(1, 400):
        stamp = 100.0 + 0.05 * k
        x = 0.4 * min(1.0, k / 100)  # creeps 0.4 m, then stays
        if checker.is_stuck(stamp_s=stamp, x_m=x, y_m=0.0):
            stuck_at = stamp
            break
    assert stuck_at is not None and 110.0 < stuck_at <= 110.1


def test_checker_stays_quiet_while_the_robot_moves():
    checker = ProgressChecker(CFG)
    checker.reset(stamp_s=0.0, x_m=0.0, y_m=0.0)
    stuck = [checker.is_stuck(stamp_s=0.05 * k, x_m=0.06 * 0.05 * k, y_m=0.0) for k in range(2000)]
    assert not any(stuck)  # 0.06 m/s: 0.5 m in 8.3 s, within the 10 s allowance


def test_guard_runs_rotate_backup_wait_then_gives_up():
    room = room_points()
    state = RobotState(3.0, 3.0, 0.0)
    guard = ProgressGuard(CFG)
    guard.reset(stamp_s=0.0, state=state)
    seen, reason, stamp = [], "", 0.0
    for _ in range(3000):
        stamp += 0.05
        decision = guard.step(stamp_s=stamp, state=state, obstacles_base=to_base(room, state))
        if decision.action is GuardAction.GIVE_UP:
            reason = decision.reason
            break
        if decision.action is GuardAction.RECOVER:
            if not seen or seen[-1] is not decision.command.reason:
                seen.append(decision.command.reason)
            state = move(state, decision.command)
        else:
            state = RobotState(state.x_m, state.y_m, state.yaw_rad)  # the planner makes no progress
    assert seen == [Reason.RECOVERY_ROTATE, Reason.RECOVERY_BACKUP, Reason.RECOVERY_WAIT]
    assert "no progress" in reason and "rotate, backup, wait" in reason
    assert 40.0 < stamp < 60.0  # 4 windows of 10 s plus the behaviours


def test_recovery_skips_a_rotation_that_would_hit_a_wall():
    room = room_points()
    state = RobotState(3.0, 0.5, 0.0)  # wall 0.5 m to the right side
    guard = ProgressGuard(ProgressConfig(behaviours=("rotate",)))
    guard.reset(stamp_s=0.0, state=state)
    commands = []
    for k in range(1, 260):
        decision = guard.step(stamp_s=0.05 * k, state=state, obstacles_base=to_base(room, state))
        if decision.action is GuardAction.RECOVER:
            commands.append(decision.command)
    assert all(abs(c.w_radps) < 1e-9 for c in commands)
    assert np.isclose(state.yaw_rad, 0.0)
