"""Scripted obstacle events: "at t = 60 s add a 0.6 m box at (x, y); remove it once the robot has
passed within 2 m" — the thesis' unmapped-obstacle test (Table 5.5).

Scenario file (YAML)::

    events:
      - at_s: 60                      # when (sim seconds); omit to fire at once
        add: {id: box1, shape: box, x: 3.0, y: 2.0, size: [0.6, 0.6, 0.6]}
      - remove: box1
        passed_within_m: 2.0          # armed when the robot's centre comes within 2 m of the
                                      # obstacle's centre, fires when it is farther again
      - remove: box2
        within_m: 1.5                 # fires as soon as the robot is within 1.5 m
    # cylinders: {id: c1, shape: cylinder, x: .., y: .., radius: 0.3, height: 1.0}

An event fires once, in file order among those due in the same tick; an ``add`` the simulator has
to refuse (the robot stands on the spot) is re-armed and retried every tick. Pure: no bus, no
clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from services.sim.world import Obstacle, WorldError, parse_obstacle

SCENARIOS_DIR = Path(__file__).parent / "scenarios"


@dataclass(frozen=True)
class Event:
    obstacle_id: str
    add: Obstacle | None  # None = remove
    at_s: float = 0.0
    within_m: float = math.nan
    passed_within_m: float = math.nan


@dataclass
class Scenario:
    events: list[Event]

    def __post_init__(self) -> None:
        self._fired = [False] * len(self.events)
        self._armed = [False] * len(self.events)
        self._retries = [0] * len(self.events)

    def rearm(self, event: Event) -> int:
        """Let a refused event fire again at the next chance; returns how often it was re-armed
        before (0 the first time, so a caller can report a refusal once)."""
        i = self.events.index(event)
        self._fired[i] = False
        self._retries[i] += 1
        return self._retries[i] - 1

    def due(self, t_s: float, robot_xy: tuple[float, float],
            positions: dict[str, tuple[float, float]]) -> list[Event]:
        """Events that fire now, given the sim time, the robot's position and where each unmapped
        obstacle currently stands. Each event fires once."""
        fired = []
        for i, ev in enumerate(self.events):
            if self._fired[i] or t_s < ev.at_s:
                continue
            if self._ready(i, ev, robot_xy, positions):
                self._fired[i] = True
                fired.append(ev)
        return fired

    def _ready(self, i: int, ev: Event, robot_xy: tuple[float, float],
               positions: dict[str, tuple[float, float]]) -> bool:
        if math.isnan(ev.within_m) and math.isnan(ev.passed_within_m):
            return True
        where = positions.get(ev.obstacle_id)
        if where is None:
            return False
        dist = math.hypot(robot_xy[0] - where[0], robot_xy[1] - where[1])
        if not math.isnan(ev.within_m):
            return dist <= ev.within_m
        if dist <= ev.passed_within_m:
            self._armed[i] = True
            return False
        return self._armed[i]


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A bundled scenario by name (``scenarios/<name>.yaml``) or a scenario file by path;
    WorldError with the reason when it is missing or does not validate."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIOS_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in SCENARIOS_DIR.glob("*.yaml"))) or "none"
            raise WorldError(f"unknown scenario {str(name_or_path)!r} (known: {known}; or give a "
                             ".yaml path)")
    try:
        raw = yaml.safe_load(path.read_text())
        return Scenario([_parse_event(e) for e in raw["events"]])
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise WorldError(f"scenario {path}: {exc}") from exc


def _parse_event(raw: dict) -> Event:
    when = {k: float(raw[k]) for k in ("at_s", "within_m", "passed_within_m") if k in raw}
    if not all(math.isfinite(v) and v >= 0 for v in when.values()):
        raise ValueError(f"event times and distances must be finite and >= 0: {raw}")
    if "add" in raw:
        spec = dict(raw["add"])
        obstacle_id = str(spec.pop("id"))
        return Event(obstacle_id, parse_obstacle({**spec, "mapped": False}), **when)
    if "remove" in raw:
        return Event(str(raw["remove"]), None, **when)
    raise ValueError(f"an event needs 'add' or 'remove': {raw}")
