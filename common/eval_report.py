"""The summary of a ``covnav eval`` matrix: per-cell statistics over seeds, the markdown in the
thesis' table layout (ours beside the thesis' numbers) and the one-line JSON summary.

A record (one run, see ``common.evaluation``) is a dict with ``cell`` (world, scenario,
local_planner, algorithm, seed), ``summary`` (the demo's JSON summary, None when the run failed)
and ``error``. Times are sim time; the thesis' "tiempo de ejecución" is the mission's duration.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from services.cpp_planner.algorithms import THESIS_NUMBERS

THESIS_CITATION = ("M. P. Valenzuela Cortés, *Desarrollo de un sistema de coverage navigation para "
                   "un robot móvil no holonómico*, memoria de Ingeniero Civil Eléctrico, Universidad "
                   "de Chile, 2024, §5.3.3")


@dataclass(frozen=True)
class ThesisTable:
    """One of the thesis' mission tables: per stack (DWA = move_base, RL = its learned local
    planner), execution time [min] and total coverage [%] per algorithm number (Table 5.1)."""

    number: str
    title: str
    time_min: dict[str, dict[int, float]]
    coverage_pct: dict[str, dict[int, float]]


def _algs_1_to_6(*values: float) -> dict[int, float]:
    return dict(zip(range(1, 7), values, strict=True))


# (world, scenario) -> the thesis' table it re-creates; figures as printed in the thesis.
THESIS_TABLES: dict[tuple[str, str], ThesisTable] = {
    ("indoor_square", ""): ThesisTable(
        "5.3", "simple closed world (entorno cerrado simple)",
        time_min={"RL": _algs_1_to_6(3.51, 2.42, 2.42, 3.34, 3.34, 6.23),
                  "DWA": _algs_1_to_6(16.00, 7.45, 11.57, 12.15, 23.28, 21.33)},
        coverage_pct={"RL": _algs_1_to_6(92.11, 79.28, 90.61, 90.41, 87.43, 97.12),
                      "DWA": _algs_1_to_6(94.21, 69.11, 93.94, 92.69, 87.02, 97.41)}),
    ("outdoor_open", ""): ThesisTable(
        "5.4", "simple open world (entorno abierto simple), 22 × 14 m area",
        time_min={"RL": _algs_1_to_6(5.24, 4.18, 7.01, 5.21, 5.47, 7.58),
                  "DWA": _algs_1_to_6(24.58, 10.15, 17.43, 24.17, 21.04, 18.50)},
        coverage_pct={"RL": _algs_1_to_6(95.90, 90.22, 95.73, 95.07, 94.53, 89.18),
                      "DWA": _algs_1_to_6(95.07, 84.86, 94.59, 94.90, 93.73, 92.42)}),
    ("indoor_square", "table_5_5"): ThesisTable(
        "5.5", "obstacle not in the map (evasión de obstáculo no identificado)",
        time_min={"RL": {1: 5.59, 6: 4.23}, "DWA": {1: 25.02, 6: 32.08}},
        coverage_pct={"RL": {1: 88.97, 6: 80.60}, "DWA": {1: 89.10, 6: 86.67}}),
}
THESIS_STACKS = ("DWA", "RL")  # ours: dwa beside the thesis' DWA; the RL stack has no counterpart


@dataclass(frozen=True)
class Spread:
    median: float
    min: float
    max: float

    @staticmethod
    def of(values: Sequence[float]) -> Spread | None:
        return Spread(statistics.median(values), min(values), max(values)) if values else None

    def text(self, fmt: str) -> str:
        if self.min == self.max:
            return format(self.median, fmt)
        return f"{format(self.median, fmt)} ({format(self.min, fmt)}–{format(self.max, fmt)})"

    def as_dict(self, digits: int) -> dict[str, float]:
        return {"median": round(self.median, digits), "min": round(self.min, digits),
                "max": round(self.max, digits)}


@dataclass(frozen=True)
class CellStats:
    """One (world, scenario, local planner, algorithm) cell over its seeds."""

    runs: int
    failed: int  # runs with no summary (an exception, a timeout of the worker, a dead process)
    coverage: Spread | None  # fraction
    time_min: Spread | None  # sim minutes
    time_over_limit: Spread | None  # sim time / time_limit_s
    collisions_max: int | None
    waypoints_failed: Spread | None
    theta_driven_rad: Spread | None  # θ_T of the ground-truth trajectory (older runs: none)
    loc_err_mean_m: Spread | None
    loc_err_p95_m: Spread | None
    real_time_factor: Spread | None
    not_succeeded: int  # missions that ended other than succeeded (incomplete, timed out, ...)


def cell_label(world: str, scenario: str) -> str:
    return f"{world}:{scenario}" if scenario else world


def cell_key(cell: dict) -> str:
    """``<world>[:<scenario>]/<local planner>/<algorithm>``: the JSON summary's cell name."""
    world = cell_label(cell["world"], cell.get("scenario", ""))
    return f"{world}/{cell['local_planner']}/{cell['algorithm']}"


def cell_stats(records: Iterable[dict]) -> CellStats:
    records = list(records)
    ok = [r["summary"] for r in records if r.get("summary") is not None]

    def spread(values: Iterable[float | None]) -> Spread | None:
        return Spread.of([v for v in values if v is not None])

    return CellStats(
        runs=len(records),
        failed=len(records) - len(ok),
        coverage=spread(s["coverage"] for s in ok),
        time_min=spread(s["sim_time_s"] / 60 for s in ok),
        time_over_limit=spread(s["sim_time_s"] / s["time_limit_s"] for s in ok if s.get("time_limit_s")),
        collisions_max=max((s["collisions"] for s in ok), default=None),
        waypoints_failed=spread(s["waypoints_failed"] for s in ok),
        theta_driven_rad=spread(s.get("theta_driven_rad") for s in ok),
        loc_err_mean_m=spread(s.get("loc_err_mean_m") for s in ok),
        loc_err_p95_m=spread(s.get("loc_err_p95_m") for s in ok),
        real_time_factor=spread(s["sim_time_s"] / s["wall_time_s"] for s in ok if s.get("wall_time_s")),
        not_succeeded=sum(1 for s in ok if s["mission_state"] != "succeeded" or s["timed_out"]),
    )


def group_cells(records: Iterable[dict]) -> dict[str, list[dict]]:
    """Records by cell key, in matrix order (world, scenario, planner, algorithm number)."""
    cells: dict[str, list[dict]] = {}
    for record in sorted(records, key=_order):
        cells.setdefault(cell_key(record["cell"]), []).append(record)
    return cells


def json_summary(records: list[dict], **counts: int) -> dict:
    """The object ``covnav eval --json`` prints as its last stdout line."""
    cells = {}
    for key, group in group_cells(records).items():
        st = cell_stats(group)
        cells[key] = {
            "runs": st.runs, "failed": st.failed, "not_succeeded": st.not_succeeded,
            "coverage": st.coverage.as_dict(4) if st.coverage else None,
            "time_min": st.time_min.as_dict(2) if st.time_min else None,
            "time_over_limit": st.time_over_limit.as_dict(2) if st.time_over_limit else None,
            "collisions_max": st.collisions_max,
            "waypoints_failed": st.waypoints_failed.as_dict(1) if st.waypoints_failed else None,
            "loc_err_mean_m": st.loc_err_mean_m.as_dict(4) if st.loc_err_mean_m else None,
            "loc_err_p95_m": st.loc_err_p95_m.as_dict(4) if st.loc_err_p95_m else None,
            "real_time_factor": st.real_time_factor.as_dict(2) if st.real_time_factor else None,
        }
    return {"runs": len(records), **counts, "cells": cells}


def markdown(records: list[dict], *, header: Sequence[str], figures: dict[str, str],
             plots: dict[tuple[str, str], str]) -> str:
    """The results page: ``header`` lines (command, machine), then per world (and scenario) and
    local planner a table in the thesis' layout, the coverage-vs-time plot and the figures.
    ``figures``: cell key -> image path (relative to the page); ``plots``: (world label,
    planner) -> image path."""
    lines = ["# Coverage missions: the thesis' system evaluation (Tables 5.3–5.5)", "", *header, ""]
    lines += [f"Thesis figures: {THESIS_CITATION}, Tables 5.3–5.5, stacks DWA (move_base) and RL "
              "(its reinforcement-learning local planner); ours: median (min–max) over seeds.", ""]
    blocks: dict[tuple[str, str], dict[str, dict[str, list[dict]]]] = {}
    for group in group_cells(records).values():
        cell = group[0]["cell"]
        planners = blocks.setdefault((cell["world"], cell.get("scenario", "")), {})
        planners.setdefault(cell["local_planner"], {})[cell["algorithm"]] = group
    for (world, scenario), planners in blocks.items():
        thesis = THESIS_TABLES.get((world, scenario))
        title = cell_label(world, scenario)
        named = f" — Table {thesis.number}: {thesis.title}" if thesis else ""
        lines += [f"## {title}{named}", ""]
        region = _first_summary(planners, "region")
        if region:
            lines += [f"Area of interest: polygon {region} (map metres).", ""]
        for planner, algorithms in planners.items():
            lines += [f"### local planner: {planner}", ""]
            lines += table(algorithms, thesis)
            lines.append("")
            if (plot := plots.get((title, planner))):
                lines += [f"![coverage against sim time, {title}, {planner}]({plot})", ""]
            shown = [(alg, figures[f"{title}/{planner}/{alg}"]) for alg in algorithms
                     if f"{title}/{planner}/{alg}" in figures]
            if shown:
                lines += ["Figures (the median-coverage seed of each algorithm, in the style of the "
                          "thesis' Fig. 5.12: covered cells green, uncovered free cells of the area "
                          "red, the area outlined in blue, the ground-truth path from dark (start) to "
                          "yellow (end), failed waypoints as magenta crosses):", ""]
                lines += [" ".join(f"![{alg}]({path})" for alg, path in shown), ""]
            errors = [(r["cell"], r["error"]) for group in algorithms.values() for r in group
                      if r.get("error")]
            for cell, error in errors:
                lines.append(f"- failed run {cell['algorithm']} seed {cell['seed']}: {error}")
            if errors:
                lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def table(algorithms: dict[str, list[dict]], thesis: ThesisTable | None) -> list[str]:
    """One block of the thesis' layout: rows time [min] and coverage [%] (ours, then the
    thesis' stacks), then our further measures; one column per algorithm, by thesis number."""
    names = sorted(algorithms, key=lambda a: THESIS_NUMBERS.get(a, 99))
    stats = {a: cell_stats(algorithms[a]) for a in names}
    head = "| metric | | " + " | ".join(f"Alg{THESIS_NUMBERS.get(a, '?')} {a}" for a in names) + " |"
    rows = [head, "| --- | --- |" + " --- |" * len(names)]

    def row(metric: str, source: str, cells: Iterable[str]) -> None:
        rows.append(f"| {metric} | {source} | " + " | ".join(cells) + " |")

    def ours(fn) -> list[str]:
        return [fn(stats[a]) if stats[a].runs > stats[a].failed else "—" for a in names]

    def thesis_row(values: dict[int, float] | None) -> list[str]:
        return [f"{values[n]:.2f}" if values and (n := THESIS_NUMBERS.get(a)) in values else "—"
                for a in names]

    row("time [min]", "ours", ours(lambda s: s.time_min.text(".2f")))
    for stack in THESIS_STACKS:
        row("", f"thesis {stack}", thesis_row(thesis.time_min.get(stack) if thesis else None))
    row("coverage [%]", "ours", ours(lambda s: _pct(s.coverage)))
    for stack in THESIS_STACKS:
        row("", f"thesis {stack}", thesis_row(thesis.coverage_pct.get(stack) if thesis else None))
    row("time / physical limit", "ours", ours(lambda s: s.time_over_limit.text(".1f")
                                             if s.time_over_limit else "—"))
    row("collisions (max)", "ours", ours(lambda s: str(s.collisions_max)))
    row("failed waypoints", "ours", ours(lambda s: s.waypoints_failed.text(".0f")))
    row("θ_T driven [rad]", "ours", ours(lambda s: s.theta_driven_rad.text(".0f")
                                          if s.theta_driven_rad else "—"))
    row("loc. error mean / p95 [mm]", "ours", ours(_loc_text))
    row("real-time factor", "ours", ours(lambda s: s.real_time_factor.text(".1f")
                                        if s.real_time_factor else "—"))
    row("runs (failed, not succeeded)", "ours",
        [f"{stats[a].runs} ({stats[a].failed}, {stats[a].not_succeeded})" for a in names])
    return rows


def _pct(spread: Spread | None) -> str:
    if spread is None:
        return "—"
    return Spread(100 * spread.median, 100 * spread.min, 100 * spread.max).text(".2f")


def _loc_text(st: CellStats) -> str:
    if st.loc_err_mean_m is None or st.loc_err_p95_m is None:
        return "—"
    return f"{1000 * st.loc_err_mean_m.median:.0f} / {1000 * st.loc_err_p95_m.median:.0f}"


def _first_summary(planners: dict[str, dict[str, list[dict]]], field: str):
    for algorithms in planners.values():
        for group in algorithms.values():
            for record in group:
                if record.get("summary") and record["summary"].get(field):
                    return record["summary"][field]
    return None


def _order(record: dict) -> tuple:
    cell = record["cell"]
    return (cell["world"], cell.get("scenario", ""), cell["local_planner"],
            THESIS_NUMBERS.get(cell["algorithm"], 99), cell["algorithm"], cell["seed"])
