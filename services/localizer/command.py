"""Send one command to a running amcl localizer (covnav/<robot>/localizer/command).

    python -m services.localizer.command global_localise
    python -m services.localizer.command set_pose X Y YAW [--std-xy-m 0.2] [--std-yaw-rad 0.1]

``global_localise`` spreads the particles over the map's free space: use it after a kidnapping
or when the initial pose is unknown (random-particle injection also recovers on its own when the
scan stops matching). ``set_pose`` re-initialises at a pose with a diagonal covariance. Prints
the service's Reply; exit status 1 when it was refused. Bus options from the environment
(COVNAV_ROBOT, COVNAV_ZENOH_*), as for every service.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from common import messages as m
from common.bus import Node, RequestError, bus_from_env


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["global_localise", "set_pose"])
    parser.add_argument("pose", nargs="*", type=float, help="set_pose: x y yaw (map frame)")
    parser.add_argument("--std-xy-m", type=float, default=0.2)
    parser.add_argument("--std-yaw-rad", type=float, default=0.1)
    args = parser.parse_args(argv)
    if args.action == "set_pose" and len(args.pose) != 3:
        parser.error("set_pose needs x y yaw")
    x, y, yaw = args.pose if args.action == "set_pose" else (0.0, 0.0, 0.0)
    cov = np.diag([args.std_xy_m**2, args.std_xy_m**2, args.std_yaw_rad**2])
    cmd = m.LocalizerCommand(stamp=0.0, action=args.action, x_m=x, y_m=y, yaw_rad=yaw,
                             covariance=cov)
    with Node("localizer_command", bus_from_env()) as node:
        try:
            reply = node.request("localizer_cmd", cmd, timeout_s=5.0)
        except RequestError as exc:
            print(f"localizer command: {exc}", file=sys.stderr)
            return 1
    assert isinstance(reply, m.Reply)
    print(f"{reply.code}: {reply.message}")
    return 0 if reply.ok else 1


if __name__ == "__main__":
    sys.exit(main())
