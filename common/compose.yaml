# covnav: one service per process. `covnav up` runs this file as local processes (no Docker);
# `docker compose up` runs the same commands in containers (see README). This file doubles as
# the dataflow diagram: x-covnav-io names each service's inputs and outputs.
#
# It ships inside the package (common/compose.yaml), so an installed covnav finds it without the
# repository; the repository's compose.yaml is a symlink to it. docker compose reads through the
# symlink and resolves relative paths (build: ., ./out) from the directory of the path it was
# given, so give it the repository's compose.yaml (the default in the repository root).
#
# Containers use host networking, so the services' default Zenoh transport (peer mode on
# 127.0.0.1 with multicast scouting on `lo`) works unchanged. To spread services over hosts, run
# a router and set COVNAV_ZENOH_MODE=client, COVNAV_ZENOH_CONNECT=tcp/<router>:7447.
# Service options come from the environment (COVNAV_<SERVICE>_<OPTION>); `covnav demo` sets them.

x-covnav: &covnav
  image: covnav:latest
  build: .
  network_mode: host
  init: true
  stop_signal: SIGTERM
  stop_grace_period: 5s
  restart: on-failure  # covnav up honours it too (back-off 1 s doubling to 30 s)

services:
  sim:
    <<: *covnav
    command: ["covnav", "run", "sim"]
    x-covnav-io:
      in: [cmd_vel]
      out: [clock, lidar, odom, ground_truth, initial_pose]
      serves: [map, obstacles]
  perception:
    <<: *covnav
    command: ["covnav", "run", "perception"]
    x-covnav-io:
      in: [lidar, clock]
      out: [scan, cloud2d]
  localizer:
    <<: *covnav
    # AMCL by default, started from the sim's initial-pose hint (COVNAV_LOCALIZER_METHOD=
    # ground_truth, a debugging aid, reads ground_truth instead)
    command: ["covnav", "run", "localizer"]
    x-covnav-io:
      in: [initial_pose, odom, scan, map, clock]
      out: [pose, map_from_odom]
      serves: [localizer_cmd]
  cpp_planner:
    <<: *covnav
    command: ["covnav", "run", "cpp_planner"]
    x-covnav-io:
      serves: [coverage_plan]
  navigation:
    <<: *covnav
    # opt-in (`covnav demo --navigation costmap`, `docker compose --profile navigation up`):
    # a costmap of the map and the lidar, paths round what the map lacks
    profiles: [navigation]
    command: ["covnav", "run", "navigation"]
    x-covnav-io:
      in: [cloud2d, pose, goal, goal_status, map, clock]
      out: [nav_path, costmap]
  local_planner:
    <<: *covnav
    command: ["covnav", "run", "local_planner"]
    x-covnav-io:
      in: [pose, cloud2d, odom, goal, area, nav_path, clock]
      out: [cmd_vel, goal_status, virtual_scan]
  coverage_tracker:
    <<: *covnav
    command: ["covnav", "run", "coverage_tracker"]
    x-covnav-io:
      in: [map, pose, ground_truth, clock]
      out: [progress, coverage_map]
      serves: [coverage_cmd]
  executive:
    <<: *covnav
    command: ["covnav", "run", "executive"]
    x-covnav-io:
      in: [map, clock, pose, goal_status, coverage_cmd, coverage_plan]
      out: [goal, plan, executive_state, area]
      serves: [mission]
  recorder:
    <<: *covnav
    command: ["covnav", "run", "recorder"]
    volumes: ["./out:/app/out"]
    x-covnav-io:
      in: ["covnav/**"]
