"""Fetching the a-priori map from ``covnav/map``, for every service that needs it."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from common import messages as m
from common.bus import RequestError
from common.grid import GridSpec, OccupancyMap, decode_png

log = logging.getLogger("covnav.map")


@dataclass(frozen=True)
class KnownMap:
    occupancy: OccupancyMap
    region: np.ndarray  # bool (H, W): area of interest
    max_speed_mps: float = 1.0  # the place's speed limit

    @property
    def spec(self) -> GridSpec:
        return self.occupancy.spec


def decode_map(msg: m.MapMsg) -> KnownMap:
    """KnownMap from a MapMsg; ValueError when it carries an error, or its images do not decode
    or disagree in size."""
    if msg.error:
        raise ValueError(f"the map server refused the request: {msg.error}")
    image = decode_png(msg.image_png)
    region = decode_png(msg.region_png) > 127 if msg.region_png else image > 250
    if region.shape != image.shape:
        raise ValueError(f"region {region.shape} and map {image.shape} differ in size")
    spec = GridSpec(msg.resolution_m, msg.origin_x_m, msg.origin_y_m, image.shape[1], image.shape[0])
    return KnownMap(OccupancyMap(image, spec, msg.name), region, msg.max_speed_mps)


class Requester(Protocol):
    """What asks for the map: a ``common.bus.Node``, or a core's ``common.runner.Ports``."""

    service: str

    def request(self, name: str, msg: m.Message, *, timeout_s: float = 10.0) -> m.Message: ...


def fetch_map(requester: Requester, *, timeout_s: float = 30.0) -> KnownMap:
    """Ask covnav/map until it answers (wall-clock wait: this is start-up, before sim time flows)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            reply = requester.request("map", m.MapRequest(stamp=0.0), timeout_s=2.0)
            assert isinstance(reply, m.MapMsg)
            known = decode_map(reply)
            log.info("map %s: %dx%d px at %.3f m/px", reply.name, known.spec.width,
                     known.spec.height, known.spec.resolution_m)
            return known
        except (RequestError, ValueError) as exc:
            if time.monotonic() > deadline:
                raise SystemExit(f"{requester.service}: no usable map on covnav/map: {exc}") from None
            time.sleep(0.5)
