"""The core each service runs (``common.runner``), for tools that build one outside its process:
``covnav replay --service NAME`` and the process-replay test tier.

``build(name, ports, argv)`` makes the core with the service's configuration exactly as its main
would (dataclass defaults < ``COVNAV_<SERVICE>_*`` env < ``argv`` options).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from common.runner import Core, Ports
from common.service import parse_config

# service -> (config module, config class, core module); the core module has make_core(cfg, ports)
SERVICES: dict[str, tuple[str, str, str]] = {
    "perception": ("services.perception.config", "PerceptionServiceConfig",
                   "services.perception.core"),
    "localizer": ("services.localizer.config", "LocalizerConfig", "services.localizer.core"),
    "cpp_planner": ("services.cpp_planner.config", "PlannerConfig", "services.cpp_planner.core"),
    "local_planner": ("services.local_planner.config", "LocalPlannerConfig",
                      "services.local_planner.core"),
    "coverage_tracker": ("services.coverage_tracker.config", "TrackerConfig",
                         "services.coverage_tracker.core"),
    "executive": ("services.executive.config", "ExecutiveConfig", "services.executive.core"),
    "navigation": ("services.navigation.config", "NavigationConfig", "services.navigation.core"),
}
# Options a core built outside its process always gets (before the caller's): no side effects
# on the files of a running stack, and nothing restored from them (a replay is deterministic).
OFFLINE_OPTIONS: dict[str, tuple[str, ...]] = {"coverage_tracker": ("--state-path", ""),
                                               "executive": ("--checkpoint-path", "")}


def build(name: str, ports: Ports, argv: Sequence[str] = ()) -> Core:
    """The core of service ``name`` with its configuration from env and ``argv``."""
    if name not in SERVICES:
        raise KeyError(f"no core for {name!r} (services with one: {', '.join(sorted(SERVICES))})")
    config_module, config_class, core_module = SERVICES[name]
    config_cls = getattr(importlib.import_module(config_module), config_class)
    cfg: Any
    cfg, _bus, _args = parse_config(name, config_cls, "", [*OFFLINE_OPTIONS.get(name, ()), *argv])
    core: Core = importlib.import_module(core_module).make_core(cfg, ports)
    return core
