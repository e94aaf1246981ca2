"""Benchmarks, replays and synthetic-data fixtures: the tools that exercise the service cores.

Nothing under ``services/`` or ``common/`` imports from here (only ``common/cli.py`` names the
benches, by module path, for ``covnav bench``). Each bench is run as ``covnav bench NAME`` (see
``covnav bench NAME --help``) or ``python -m bench.MODULE``:

| NAME / module | what it measures |
|---|---|
| ``cpp`` — ``cpp_planner`` | the coverage planners on map sets (thesis Table 5.2; ``--scale``) |
| ``perception`` — ``perception`` | milliseconds per perception stage on synthetic clouds |
| ``localizer`` — ``localizer`` | the particle filter: update time, accuracy, kidnap recovery |
| ``local_planner`` — ``local_planner`` | one local-planner cycle |
| ``sim`` — ``sim`` | physics and lidar cost per sim second, real-time factor |
| ``tracker`` — ``tracker`` | one coverage-tracker update |
| ``costmap`` — ``costmap`` | costmap update and global-planner plan times |
| ``recording`` — ``recording`` | the cost of recording a demo mission |
| ``barrage`` — ``barrage`` | a mission while a hostile session floods every key with garbage |

Not benches of ``covnav bench`` themselves:
- ``localizer_mission`` (localisation accuracy of the running stack) and ``localizer_kidnap``
  (kidnapped robot on the live stack): parts of ``covnav bench localizer --drive``, ``--mission``
  and ``--kidnap``; no command of their own;
- ``localizer_drive``: ``python -m bench.localizer_drive``, a lawnmower drive of a running stack
  scored against ground truth (the helpers the two above steer with);
- ``localizer_replay``: ``python -m bench.localizer_replay record|record-mission|replay``, a drive
  recorded to ``.npz`` once and replayed through the amcl localizer offline;
- ``cpp_planner_timing``: ``python -m bench.cpp_planner_timing``, CPU time of single plans
  (``--profile``);
- ``local_planner_mission``: ``python -m bench.local_planner_mission``, direct goals against a
  stack it starts.

``bench/fixtures/`` holds the synthetic data the benches and the unit tests share
(``perception``: OS0-like clouds; ``localizer``: a room, ray casting, a drive with slipping
odometry; ``navigation``: 2D lidar returns on a grid; ``building_map``: generated building maps,
``python -m bench.fixtures.building_map --out DIR``). They are in the installed package, beside
the benches, because the benches use them at run time and ``tests/`` is not installed.
"""
