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
    candidates, with the counts of E kept per node in Python lists (``_RingCounts``), which is
    several times faster than numpy on so few; a jump scores every unvisited node with
    ``_least_energy``. Both give the same E and the same tie-break (the first minimum in
    neighbour order), up to rounding in exact ties of the turn term.
    """
    counts = _RingCounts.of(nodes)
    visited = (~nodes.useful).tolist()
    for k in np.flatnonzero(~nodes.useful).tolist():  # already-covered nodes count as visited
        counts.visit(k)
    visited[first] = True
    counts.visit(first)
    walk, heading_rad = [first], _initial_heading(nodes, first)
    neighbours = nodes.neighbours.tolist()
    n_visited, obstacle_term = counts.n_visited, counts.obstacle_term
    step_dist = [math.hypot(dr, dc) * spacing_px / spacing_px for dr, dc in LATTICE_STEPS.tolist()]
    step_rad = [math.atan2(-dr, dc) for dr, dc in LATTICE_STEPS.tolist()]
    n_left = visited.count(False)
    while n_left:
        here = walk[-1]
        best, best_energy, best_rad = -1, math.inf, 0.0
        for d, n in enumerate(neighbours[here]):
            if n < 0 or visited[n]:
                continue
            turn = abs(math.atan2(math.sin(step_rad[d] - heading_rad),
                                  math.cos(step_rad[d] - heading_rad)))
            energy = (step_dist[d] + turn / (math.pi / 2) + (4.0 - 0.5 * n_visited[n])
                      + obstacle_term[n])
            if energy < best_energy:
                best, best_energy, best_rad = n, energy, step_rad[d]
        if best >= 0:
            nxt, heading_rad = best, best_rad
        else:
            targets = np.flatnonzero(~np.array(visited))
            dist_px = setup.paths.distances(nodes.points[here], nodes.points[targets])[0]
            nxt, heading_rad = _least_energy(nodes, counts, here, targets, dist_px / spacing_px,
                                             heading_rad)
        visited[nxt] = True
        n_left -= 1
        counts.visit(nxt)
        walk.append(nxt)
    return np.array(walk)


def _least_energy(nodes, counts, here, targets, dist_d0, heading_rad):
    """The target node of least E(l, n) and the heading of the move to it."""
    d_ij = nodes.ij[targets] - nodes.ij[here]
    step_rad = np.arctan2(-d_ij[:, 0], d_ij[:, 1])
    turn = np.abs(np.angle(np.exp(1j * (step_rad - heading_rad))))
    energy = (dist_d0 + turn / (np.pi / 2) + (4.0 - 0.5 * np.array(counts.n_visited)[targets])
              + np.array(counts.obstacle_term)[targets])
    best = int(np.argmin(energy))
    return int(targets[best]), float(step_rad[best])


def _initial_heading(nodes: LatticeNodes, first: int) -> float:
    """Heading towards the first free 4-neighbour (0, π/2, π, −π/2 in lattice terms), else 0."""
    for d, heading in ((4, 0.0), (1, math.pi / 2), (3, math.pi), (6, -math.pi / 2)):
        if nodes.neighbours[first, d] >= 0:
            return heading
    return 0.0


@dataclass
class _RingCounts:
    """Per node, the counts of E over the 8 lattice cells around it (its ring), in Python lists.

    ``n_visited[n]``: visited nodes in n's ring (visiting m adds one in each node of m's ring,
    the relation being symmetric); ``obstacle_term[n]`` = 0.72 − 0.09·(cells of the ring that
    hold no node, off the lattice included).
    """

    ring: list[list[int]]  # node k → the nodes in the 8 lattice cells around it
    n_visited: list[float]
    obstacle_term: list[float]

    @classmethod
    def of(cls, nodes: LatticeNodes) -> _RingCounts:
        h, w = nodes.node_of.shape
        around = nodes.ij[:, None, :] + LATTICE_STEPS[None]
        inside = ((around[..., 0] >= 0) & (around[..., 0] < h)
                  & (around[..., 1] >= 0) & (around[..., 1] < w))
        around = np.clip(around, 0, [h - 1, w - 1])
        found = np.where(inside, nodes.node_of[around[..., 0], around[..., 1]], -1)
        n_obstacle = np.count_nonzero(found < 0, axis=1).astype(float)
        ring = [[int(n) for n in row if n >= 0] for row in found.tolist()]
        return cls(ring, [0.0] * len(ring), (0.72 - 0.09 * n_obstacle).tolist())

    def visit(self, k: int) -> None:
        n_visited = self.n_visited
        for n in self.ring[k]:
            n_visited[n] += 1.0
