"""Each demo keeps its services' restart state (tracker state, executive and sim checkpoints) in
a directory of its own, so a new demo never resumes the last one's mission or robot pose, on the
same Zenoh group neither."""

from common.demo import DemoOptions, stack_env

STATE_KEYS = ("COVNAV_COVERAGE_TRACKER_STATE_PATH", "COVNAV_EXECUTIVE_CHECKPOINT_PATH",
              "COVNAV_SIM_CHECKPOINT_PATH")


def test_two_demos_on_one_group_share_no_state_file():
    opts = DemoOptions(group="224.0.0.224:30001")
    first, second = stack_env(opts), stack_env(opts)
    assert first["COVNAV_ZENOH_GROUP"] == second["COVNAV_ZENOH_GROUP"]
    for name in STATE_KEYS:
        assert first[name].startswith("out/demo/30001-") and first[name] != second[name]
    assert len({first[name].rsplit("/", 1)[0] for name in STATE_KEYS}) == 1  # one directory
