"""cpp_planner service configuration (the handler's options)."""

from services.cpp_planner.handler import HandlerConfig as PlannerConfig

__all__ = ["PlannerConfig"]
