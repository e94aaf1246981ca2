"""Grid-based local energy minimisation: always step to the grid neighbour of least "energy".

Source: R. Bormann, J. Hampp, M. Hägele, "New brooms sweep clean – an autonomous robotic cleaning
assistant for professional office cleaning", ICRA 2015, as implemented by ipa_room_exploration's
``EnergyFunctionalExplorator`` (algorithm 6; thesis planner "local energy minimisation"). As in ipa:
the room is rotated to its main direction; nodes sit on the cell grid of spacing
coverage_radius·√2 (``completeCellTest``); from node l the next node n is the unvisited
8-neighbour minimising

    E(l, n) = ‖n − l‖/d0 + |Δθ|/(π/2) + (4 − 0.5·#visited free neighbours of n)
              + (0.72 − 0.09·#obstacle neighbours of n),

d0 = grid spacing, Δθ = turn from the current heading; with no unvisited neighbour, the minimum of
E over all unvisited nodes is taken (a jump). The initial heading points to a free 4-neighbour.
ipa has no parameters besides the grid spacing.

Defects of ipa fixed here:
- ipa starts at the "corner" node (≤ 3 free neighbours) nearest the start; the planner contract
  asks for the reachable node nearest the start, so the walk starts there.
- ipa's jumps use the straight distance and are driven as straight lines through walls; here the
  jump's distance term and the driven link use grid paths through ``centre_free``.
- Cells of the wall band that the walk's sweep misses (the footprint swept along its free
  links, ``GridSetup.with_gaps``) get extra points at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from services.cpp_planner.geometry import LATTICE_STEPS, GridSetup, LatticeNodes, params_from
from services.cpp_planner.problem import CoverageProblem


@dataclass(frozen=True)
class EnergyFunctionalParams:
    wall_gap_tolerance_m: float = 0.03  # see GridSetup.gap_points; not in ipa


def plan(problem: CoverageProblem) -> np.ndarray:
    """(N, 3) ``[row, col, yaw_rad]`` poses of the energy-minimising walk from the start."""
    params = params_from(EnergyFunctionalParams, problem.params)
    setup = GridSetup.of(problem)
    nodes = LatticeNodes.of(setup, spacing_px=problem.grid_spacing_px)
    first = setup.nearest_to_start(nodes.points)
    walk = _walk(nodes, setup, first=first, spacing_px=problem.grid_spacing_px)
    tolerance_px = params.wall_gap_tolerance_m / problem.resolution_m
    return setup.poses(setup.with_gaps(nodes.points[walk], tolerance_px=tolerance_px))


def _walk(nodes: LatticeNodes, setup: GridSetup, *, first: int, spacing_px: float) -> np.ndarray:
    """Visiting order of node indices until every useful node is visited.

    The step to a neighbour (nearly every step) is scored in plain Python over the ≤ 8
    candidates, which is several times faster than numpy on so few; a jump scores every
    unvisited node with ``_least_energy``. Both give the same E and the same tie-break (the
    first minimum in neighbour order), up to rounding in exact ties of the turn term.
    """
    counts = _NeighbourCounts.of(nodes)
    visited = ~nodes.useful
    visited[first] = True
    counts.visit(nodes.ij[first])
    walk, heading_rad = [first], _initial_heading(nodes, first)
    neighbours = nodes.neighbours.tolist()
    ij = nodes.ij.tolist()
    step_dist = [math.hypot(dr, dc) * spacing_px / spacing_px for dr, dc in LATTICE_STEPS.tolist()]
    step_rad = [math.atan2(-dr, dc) for dr, dc in LATTICE_STEPS.tolist()]
    n_left = int(np.count_nonzero(~visited))
    while n_left:
        here = walk[-1]
        best, best_energy, best_rad = -1, math.inf, 0.0
        for d, n in enumerate(neighbours[here]):
            if n < 0 or visited[n]:
                continue
            turn = abs(math.atan2(math.sin(step_rad[d] - heading_rad),
                                  math.cos(step_rad[d] - heading_rad)))
            r, c = ij[n][0] + 1, ij[n][1] + 1
            energy = (step_dist[d] + turn / (math.pi / 2) + (4.0 - 0.5 * counts.visited[r, c])
                      + (0.72 - 0.09 * counts.obstacle[r, c]))
            if energy < best_energy:
                best, best_energy, best_rad = n, energy, step_rad[d]
        if best >= 0:
            nxt, heading_rad = best, best_rad
        else:
            targets = np.flatnonzero(~visited)
            dist_px = setup.paths.distances(nodes.points[here], nodes.points[targets])[0]
            nxt, heading_rad = _least_energy(nodes, counts, here, targets, dist_px / spacing_px,
                                             heading_rad)
        visited[nxt] = True
        n_left -= 1
        counts.visit(nodes.ij[nxt])
        walk.append(nxt)
    return np.array(walk)


def _least_energy(nodes, counts, here, targets, dist_d0, heading_rad):
    """The target node of least E(l, n) and the heading of the move to it."""
    d_ij = nodes.ij[targets] - nodes.ij[here]
    step_rad = np.arctan2(-d_ij[:, 0], d_ij[:, 1])
    turn = np.abs(np.angle(np.exp(1j * (step_rad - heading_rad))))
    rows, cols = nodes.ij[targets, 0] + 1, nodes.ij[targets, 1] + 1
    energy = (dist_d0 + turn / (np.pi / 2) + (4.0 - 0.5 * counts.visited[rows, cols])
              + (0.72 - 0.09 * counts.obstacle[rows, cols]))
    best = int(np.argmin(energy))
    return int(targets[best]), float(step_rad[best])


def _initial_heading(nodes: LatticeNodes, first: int) -> float:
    """Heading towards the first free 4-neighbour (0, π/2, π, −π/2 in lattice terms), else 0."""
    for d, heading in ((4, 0.0), (1, math.pi / 2), (3, math.pi), (6, -math.pi / 2)):
        if nodes.neighbours[first, d] >= 0:
            return heading
    return 0.0


@dataclass
class _NeighbourCounts:
    """Per lattice cell (padded by one): visited free neighbours and obstacle neighbours."""

    visited: np.ndarray  # float (I+2, J+2)
    obstacle: np.ndarray  # float (I+2, J+2)
    free: np.ndarray  # bool (I+2, J+2)

    @classmethod
    def of(cls, nodes: LatticeNodes) -> _NeighbourCounts:
        free = np.pad(nodes.node_of >= 0, 1)
        ring = np.ones((3, 3), np.float32)
        ring[1, 1] = 0
        obstacle = cv2.filter2D((~free).astype(np.float32), -1, ring,
                                borderType=cv2.BORDER_CONSTANT).astype(float)
        counts = cls(np.zeros(free.shape), obstacle, free)
        for r, c in nodes.ij[~nodes.useful] + 1:  # already-covered nodes count as visited
            counts._add(r, c)
        return counts

    def visit(self, ij: np.ndarray) -> None:
        self._add(int(ij[0]) + 1, int(ij[1]) + 1)

    def _add(self, r: int, c: int) -> None:
        self.visited[r - 1 : r + 2, c - 1 : c + 2] += 1.0
        self.visited[r, c] -= 1.0
