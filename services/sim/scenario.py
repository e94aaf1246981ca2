"""Scripted obstacle events: "at t = 60 s add a 0.6 m box at (x, y); remove it once the robot has
passed within 2 m" — the thesis' unmapped-obstacle test (Table 5.5) — and walkers.

Scenario file (YAML)::

    world: indoor_square              # optional: the world it is written for
    events:
      - at_s: 60                      # when (sim seconds); omit to fire at once
        add: {id: box1, shape: box, x: 3.0, y: 2.0, size: [0.6, 0.6, 0.6]}
      - remove: box1
        passed_within_m: 2.0          # armed when the robot's centre comes within 2 m of the
                                      # obstacle's centre, fires when it is farther again
      - remove: box2
        within_m: 1.5                 # fires as soon as the robot is within 1.5 m
      - walk: {id: person, shape: cylinder, radius: 0.25, height: 1.7,
               path: [[1.0, 3.0], [5.0, 3.0]], speed_mps: 0.7, stop_within_m: 0.3}
    # cylinders: {id: c1, shape: cylinder, x: .., y: .., radius: 0.3, height: 1.0}
    # any obstacle may float: z (its bottom's height), e.g. a table top above the map's plane

An ``add`` takes the world format's obstacle fields (worlds/indoor_square.yaml), ``z`` included.
A ``walk`` adds its obstacle at the path's first point, then walks it to the last and back, for
ever, stopping while the robot is within ``stop_within_m`` ahead of it (services/sim/walker.py);
``remove`` takes it away. An event fires once, in file order among those due in the same tick;
an ``add`` or ``walk`` the simulator has to refuse (the robot stands on the spot) is re-armed and
retried every tick, and a later ``remove`` of it waits until it is in. A file that does not
validate is refused with the line of the offending event. Pure: no bus, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from services.sim.walker import WalkSpec
from services.sim.world import Obstacle, World, WorldError, parse_obstacle

SCENARIOS_DIR = Path(__file__).parent / "scenarios"
EVENT_KEYS = frozenset({"at_s", "within_m", "passed_within_m", "add", "remove", "walk"})
MAX_WALK_SPEED_MPS = 3.0


@dataclass(frozen=True)
class Event:
    obstacle_id: str
    add: Obstacle | None  # None = remove
    at_s: float = 0.0
    within_m: float = math.nan
    passed_within_m: float = math.nan
    walk: WalkSpec | None = None  # with ``add``: the obstacle walks this path
    line: int = 0  # line of the event in its file (0: built in code)


@dataclass(frozen=True)
class ScenarioProgress:
    """How far a scenario has run, per event in file order: fired, armed (a ``passed_within_m``
    remove whose obstacle the robot came near), and how often a refused add was re-armed."""

    fired: tuple[bool, ...]
    armed: tuple[bool, ...]
    retries: tuple[int, ...]


@dataclass
class Scenario:
    events: list[Event]
    world: str = ""  # the world the scenario is written for ("" = any)

    def __post_init__(self) -> None:
        self._fired = [False] * len(self.events)
        self._armed = [False] * len(self.events)
        self._retries = [0] * len(self.events)

    def progress(self) -> ScenarioProgress:
        return ScenarioProgress(tuple(self._fired), tuple(self._armed), tuple(self._retries))

    def restore(self, progress: ScenarioProgress) -> None:
        """Go on from ``progress`` (of this scenario); ValueError, unchanged, when it has another
        number of events."""
        counts = {len(progress.fired), len(progress.armed), len(progress.retries)}
        if counts != {len(self.events)}:
            raise ValueError(f"progress of {sorted(counts)} events, the scenario has "
                             f"{len(self.events)}")
        self._fired = list(progress.fired)
        self._armed = list(progress.armed)
        self._retries = list(progress.retries)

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
        fired: list[Event] = []
        for i, ev in enumerate(self.events):
            if self._fired[i] or t_s < ev.at_s:
                continue
            if ev.add is None and any(e.obstacle_id == ev.obstacle_id for e in fired):
                continue  # added in this very tick (if the sim takes it): removed from the next
            if self._ready(i, ev, robot_xy, positions):
                self._fired[i] = True
                fired.append(ev)
        return fired

    def obstacles(self) -> list[tuple[str, Obstacle]]:
        """Every obstacle the scenario adds (a walker where it starts), in file order."""
        return [(ev.obstacle_id, ev.add) for ev in self.events if ev.add is not None]

    def _ready(self, i: int, ev: Event, robot_xy: tuple[float, float],
               positions: dict[str, tuple[float, float]]) -> bool:
        if ev.add is None and self._add_pending(i, ev.obstacle_id):
            return False  # its add is still being retried: the remove waits for it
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


    def _add_pending(self, i: int, obstacle_id: str) -> bool:
        """Whether an earlier add of ``obstacle_id`` has not fired (yet, or again)."""
        return any(not self._fired[k] and e.add is not None and e.obstacle_id == obstacle_id
                   for k, e in enumerate(self.events[:i]))


def misfit(scenario: Scenario, world: World, world_arg: str) -> str:
    """Why ``scenario`` cannot run in ``world`` (named ``world_arg`` on the command line), or ""
    when it can: written for another world, or an obstacle outside this one's bounds."""
    if scenario.world and scenario.world not in (world_arg, world.name):
        return f"written for world {scenario.world}, not {world_arg}"
    xmin, ymin, xmax, ymax = world.bounds_m
    for obstacle_id, o in scenario.obstacles():
        if not (xmin <= o.x_m <= xmax and ymin <= o.y_m <= ymax):
            return (f"obstacle {obstacle_id} at ({o.x_m:g}, {o.y_m:g}) lies outside the world "
                    f"{world_arg} (x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g} m)")
    return ""


def known_scenarios() -> list[str]:
    """The names of the bundled scenarios (``scenarios/*.yaml``), sorted."""
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A bundled scenario by name (``scenarios/<name>.yaml``) or a scenario file by path;
    WorldError with the reason (and the line, where there is one) when it is missing or does not
    validate."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIOS_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            known = ", ".join(known_scenarios()) or "none"
            raise WorldError(f"unknown scenario {str(name_or_path)!r} (known: {known}; or give a "
                             ".yaml path)")
    try:
        text = path.read_text()
    except OSError as exc:
        raise WorldError(f"scenario {path}: cannot read it ({exc.strerror})") from None
    return parse_scenario(text, where=str(path))


def parse_scenario(text: str, *, where: str = "<text>") -> Scenario:
    """A scenario from its YAML text; WorldError ``scenario <where> line N: reason``."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 1
        raise WorldError(f"scenario {where} line {line}: not valid YAML "
                         f"({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("events"), list):
        raise WorldError(f"scenario {where} line 1: needs a mapping with an 'events' list")
    unknown = set(raw) - {"world", "events"}
    if unknown:
        raise WorldError(f"scenario {where} line 1: unknown keys {sorted(unknown)} "
                         "(world, events)")
    lines = _event_lines(root, len(raw["events"]))
    events = []
    for raw_event, line in zip(raw["events"], lines, strict=True):
        try:
            events.append(_parse_event(raw_event, line))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            reason = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
            raise WorldError(f"scenario {where} line {line}: {reason}") from None
    return Scenario(events, world=str(raw.get("world") or ""))


def _event_lines(root: yaml.Node | None, n: int) -> list[int]:
    """The 1-based line of each item of the top-level ``events`` sequence."""
    if isinstance(root, yaml.MappingNode):
        for key_node, value in root.value:
            if key_node.value == "events" and isinstance(value, yaml.SequenceNode):
                return [item.start_mark.line + 1 for item in value.value]
    return [1] * n


def _parse_event(raw: object, line: int) -> Event:
    if not isinstance(raw, dict):
        raise ValueError(f"an event is a mapping, got {raw!r}")
    unknown = set(raw) - EVENT_KEYS
    if unknown:
        raise ValueError(f"unknown event keys {sorted(unknown)} ({', '.join(sorted(EVENT_KEYS))})")
    actions = [k for k in ("add", "remove", "walk") if k in raw]
    if len(actions) != 1:
        raise ValueError(f"an event needs exactly one of add, remove, walk: {raw}")
    at_s, within_m, passed_m = (float(raw.get(k, default)) for k, default in (
        ("at_s", 0.0), ("within_m", math.nan), ("passed_within_m", math.nan)))
    given = [float(raw[k]) for k in ("at_s", "within_m", "passed_within_m") if k in raw]
    if not all(math.isfinite(v) and v >= 0 for v in given):
        raise ValueError(f"event times and distances must be finite and >= 0: {raw}")
    if "remove" in raw:
        return Event(str(raw["remove"]), None, at_s, within_m, passed_m, line=line)
    spec = dict(raw[actions[0]])
    obstacle_id = str(spec.pop("id"))
    walk = _parse_walk(spec) if actions[0] == "walk" else None
    if walk is not None:
        spec["x"], spec["y"] = walk.path_m[0]
    return Event(obstacle_id, parse_obstacle({**spec, "mapped": False}), at_s, within_m, passed_m,
                 walk=walk, line=line)


def _parse_walk(spec: dict) -> WalkSpec:
    """Pops the walk fields (path, speed_mps, stop_within_m) off an obstacle spec."""
    path = tuple((float(p[0]), float(p[1])) for p in spec.pop("path"))
    speed = float(spec.pop("speed_mps"))
    stop = float(spec.pop("stop_within_m", WalkSpec.stop_within_m))
    if len(path) < 2 or not all(math.isfinite(v) for p in path for v in p):
        raise ValueError("a walk needs a path of >= 2 finite [x, y] points")
    if any(a == b for a, b in zip(path, path[1:], strict=False)):
        raise ValueError("a walk's consecutive path points must differ")
    if not 0 < speed <= MAX_WALK_SPEED_MPS:
        raise ValueError(f"speed_mps must be in (0, {MAX_WALK_SPEED_MPS:g}], got {speed}")
    if not (math.isfinite(stop) and stop >= 0):
        raise ValueError(f"stop_within_m must be finite and >= 0, got {stop}")
    return WalkSpec(path, speed, stop)
