"""coverage_true on synthetic cases: a cell under an obstacle for the whole mission does not count,
a cell that was freed (or that a walker only passed over) does, ground under a table top above
the robot does; and the demo's summary carries coverage_true and the clearance minima."""

from __future__ import annotations

import math

import numpy as np

from common import messages as m
from common.demo import DemoOptions, Evaluator, _summary, print_summary
from common.grid import FREE_PX, GridSpec, OccupancyMap
from common.mapclient import KnownMap
from common.true_world import TrueFree, blocked_cells
from services.coverage_tracker.tracker import covered_fraction

SPEC = GridSpec(0.1, 0.0, 0.0, 40, 40)  # 4 m x 4 m, 1,600 cells
STAYS = m.Prism(obstacle_id="stays", shape="box", x_m=1.0, y_m=1.0, size_m=(0.4, 0.4, 0.5))
GOES = m.Prism(obstacle_id="goes", shape="box", x_m=3.0, y_m=3.0, size_m=(0.4, 0.4, 0.5))
TOP = m.Prism(obstacle_id="top", shape="box", x_m=2.0, y_m=1.0, size_m=(1.0, 0.6, 0.04), z_m=0.72)


def world(version: int, *prisms: m.Prism, stamp: float = 0.0) -> m.TrueWorld:
    return m.TrueWorld(stamp=stamp, version=version, obstacles=list(prisms))


def cells(prism: m.Prism) -> np.ndarray:
    return blocked_cells(SPEC, [prism], below_m=0.55)


def test_a_cell_blocked_all_along_does_not_count_and_a_freed_one_does():
    free = TrueFree(SPEC, below_m=0.55)
    free.add(world(1, STAYS, GOES, TOP))
    free.add(world(1, STAYS, GOES, TOP))  # the 1 Hz repeat changes nothing
    free.add(world(2, STAYS, TOP))  # "goes" was taken away
    area = np.ones((SPEC.height, SPEC.width), bool)
    coverable = free.coverable(area)
    assert 16 <= cells(STAYS).sum() <= 25 and cells(GOES).sum() == cells(STAYS).sum()
    assert not coverable[cells(STAYS)].any()  # under "stays" the whole time
    assert coverable[cells(GOES)].all()  # freed: coverable
    assert not cells(TOP).any()  # a table top above the robot blocks no ground
    assert coverable.sum() == area.sum() - cells(STAYS).sum()
    assert free.seen_s == {"stays": (0.0, 0.0), "goes": (0.0, 0.0), "top": (0.0, 0.0)}

    covered = area & ~cells(STAYS) & ~cells(GOES)  # the robot never went where "goes" stood
    assert covered_fraction(covered, coverable) < 1.0
    assert covered_fraction(covered | cells(GOES), coverable) == 1.0


def test_a_walker_blocks_no_cell_for_good_and_nothing_is_blocked_before_a_sample():
    free = TrueFree(SPEC, below_m=0.55)
    area = np.ones((SPEC.height, SPEC.width), bool)
    assert free.coverable(area).all()
    for k in range(10):
        walker = m.Prism(obstacle_id="person", shape="cylinder", x_m=0.5 + 0.3 * k, y_m=2.0,
                         size_m=(0.25, 1.7))
        free.add(world(k, walker, stamp=0.5 + k))
    assert free.coverable(area).all()
    assert free.seen_s == {"person": (0.5, 9.5)}  # when it was seen first and last


def test_the_demo_summary_reports_coverage_true_and_the_clearance_minima(capsys):
    image = np.full((SPEC.height, SPEC.width), FREE_PX, np.uint8)
    known = KnownMap(OccupancyMap(image, SPEC, "synthetic"), np.ones(image.shape, bool))
    ev = Evaluator(known)
    ev.true_free.add(world(1, STAYS))
    for k, clearance in enumerate((0.8, 0.05, 0.3)):
        ev.add(m.GroundTruth(stamp=0.1 * k, x_m=0.5 + 0.4 * k, y_m=2.0, yaw_rad=0.0,
                             clearance_m=clearance, clearance_unmapped_m=clearance + 0.5))
    summary = _summary(DemoOptions(scenario="synthetic"), known, ev, None, None, None,
                       timed_out=False)
    assert summary["scenario"] == "synthetic" and summary["unmapped_seen_s"] == {"stays": [0, 0]}
    assert summary["min_clearance_m"] == 0.05 and summary["min_clearance_unmapped_m"] == 0.55
    assert summary["coverage_true"] > summary["coverage"] > 0  # a smaller, truer denominator
    assert summary["true_free_m2"] == round((SPEC.width * SPEC.height - cells(STAYS).sum())
                                            * 0.01, 2)
    print_summary({**summary, "wall_time_s": 1.0}, as_json=False)
    line = next(t for t in capsys.readouterr().out.splitlines() if "scenario" in t)
    assert line == (f"  scenario synthetic: coverage_true {summary['coverage_true']:.4f} of "
                    f"{summary['true_free_m2']} m² free in the true world; min clearance 0.050 m "
                    "to any object, 0.550 m to those the map lacks")


def test_the_demo_summary_reports_the_driven_theta_t():
    image = np.full((SPEC.height, SPEC.width), FREE_PX, np.uint8)
    known = KnownMap(OccupancyMap(image, SPEC, "synthetic"), np.ones(image.shape, bool))
    ev = Evaluator(known)
    # forward, a quarter turn left, a quarter turn right across ±π, and back: |Δyaw| summed
    for k, yaw in enumerate((0.0, 0.0, math.pi / 2, math.pi / 2, 3.0, -3.0, -3.0)):
        ev.add(m.GroundTruth(stamp=0.1 * k, x_m=1.0 + 0.1 * k, y_m=2.0, yaw_rad=yaw))
    summary = _summary(DemoOptions(), known, ev, None, None, None, timed_out=False)
    assert summary["theta_driven_rad"] == round(math.pi / 2 + (3.0 - math.pi / 2)
                                                + (2 * math.pi - 6.0), 1)
