"""Bio-inspired neural-network coverage: the robot climbs the activity landscape of a neuron grid.

Source: S. X. Yang, C. Luo, "A neural network approach to complete coverage path planning",
IEEE Trans. SMC-B 34(1), 2004, as implemented by ipa_room_exploration's
``NeuralNetworkExplorator`` (algorithm 3; Bormann et al., ICRA 2018). As in ipa: the room is
rotated to its main direction; one neuron per grid cell (spacing coverage_radius·√2, centres at
``min + spacing/2``, ``completeCellTest``); 8-neighbour weights ``mu / distance_px``; the shunting
equation

    dx/dt = −A·x + (B − x)·(max(I, 0) + Σ_j w_j·max(x_j, 0)) − (D + x)·max(−I, 0)

with I = +E (unvisited), 0 (visited), −E (obstacle); the next neuron is the neighbour maximising
``x_j + delta_theta_weight·(1 − |Δθ|/π)``; ipa's defaults A 17, B 5, D 7, E 80, mu 1.03,
delta_theta_weight 0.15, step 0.008.

Defects of ipa fixed here:
- ipa starts at the first free neuron in row-major order and ignores the start pose; here the walk
  starts at the reachable neuron nearest the start.
- ipa integrates 100 Euler steps of 0.008 after every move. That is a relaxation to the equation's
  equilibrium (its contraction (1 − 0.008·A)^100 ≈ 5e-7), so by default the equilibrium
  x = (B·(I⁺ + s) − D·I⁻) / (A + I⁺ + s + I⁻) is solved directly by fixed-point sweeps over a
  numpy array (a few sweeps; ``euler_updates_per_move > 0`` restores ipa's integration).
- With these weights the activity drops about 100× per neuron, so in a dead end ipa wanders until
  its cycle or failure counters stop it and leaves the rest uncovered. Here, when no neighbour is
  unvisited, the robot goes to the unvisited neuron nearest along grid paths.
- Cells of the wall band that the walk's sweep misses (the footprint swept along its free
  links, ``GridSetup.with_gaps``) get extra points at the end; links that would cross obstacles
  follow grid paths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from services.cpp_planner.geometry import LATTICE_STEPS, GridSetup, LatticeNodes, params_from
from services.cpp_planner.problem import CoverageProblem, PlanningTimeout


@dataclass(frozen=True)
class NeuralNetworkParams:
    step_size: float = 0.008  # Euler step (only with euler_updates_per_move > 0)
    A: float = 17.0  # passive decay
    B: float = 5.0  # upper activity bound
    D: float = 7.0  # lower activity bound
    E: float = 80.0  # external input magnitude
    mu: float = 1.03  # lateral weight numerator
    delta_theta_weight: float = 0.15  # preference for keeping the heading
    euler_updates_per_move: int = 0  # 0 = solve the equilibrium; ipa: 100 Euler steps
    initial_updates: int = 100  # ipa: 100 updates before the first move
    tolerance: float = 1e-6  # equilibrium sweeps stop when no activity changes more
    max_moves_per_neuron: float = 4.0  # move budget; exhausted → PlanningTimeout
    wall_gap_tolerance_m: float = 0.03  # see GridSetup.gap_points; not in ipa


def plan(problem: CoverageProblem) -> np.ndarray:
    """(N, 3) ``[row, col, yaw_rad]`` poses of the neural-network walk from the start."""
    params = params_from(NeuralNetworkParams, problem.params)
    setup = GridSetup.of(problem)
    nodes = LatticeNodes.of(setup, spacing_px=problem.grid_spacing_px)
    first = setup.nearest_to_start(nodes.points)
    walk = _walk(nodes, setup, params, first=first, spacing_px=problem.grid_spacing_px)
    points = nodes.points[walk]
    tolerance_px = params.wall_gap_tolerance_m / problem.resolution_m
    return setup.poses(setup.with_gaps(points, tolerance_px=tolerance_px))


def _walk(
    nodes: LatticeNodes, setup: GridSetup, params: NeuralNetworkParams, *, first: int,
    spacing_px: float,
) -> np.ndarray:
    """Visiting order of node indices: moves to neighbours, jumps out of dead ends."""
    state = _Network.of(nodes, params, spacing_px=spacing_px)
    state.visit(first)
    state.settle(params.initial_updates)
    walk, heading_rad = [first], 0.0
    budget = int(params.max_moves_per_neuron * len(nodes.points)) + 1
    while state.unvisited_useful().any():
        if len(walk) > budget:
            raise PlanningTimeout(f"neural network walk exceeded {budget} moves")
        nxt, heading_rad = _next_neuron(state, nodes, setup, walk[-1], heading_rad, params)
        state.visit(nxt)
        state.settle(params.euler_updates_per_move or params.initial_updates)
        walk.append(nxt)
    return np.array(walk)


def _next_neuron(state, nodes, setup, here: int, heading_rad: float, params):
    """Best neighbour by activity + heading bonus, or the nearest unvisited neuron by grid path."""
    cand = nodes.neighbours[here]
    dirs = np.flatnonzero(cand >= 0)
    if len(dirs) and not state.visited[cand[dirs]].all():
        step_rad = np.arctan2(-LATTICE_STEPS[dirs, 0], LATTICE_STEPS[dirs, 1])
        turn = np.abs(np.angle(np.exp(1j * (step_rad - heading_rad))))
        score = state.activity_of(cand[dirs]) + params.delta_theta_weight * (1 - turn / np.pi)
        best = int(np.argmax(score))
        return int(cand[dirs[best]]), float(step_rad[best])
    targets = np.flatnonzero(state.unvisited_useful())
    dist = setup.paths.distances(nodes.points[here], nodes.points[targets])[0]
    goal = int(targets[int(np.argmin(dist))])
    d_ij = nodes.ij[goal] - nodes.ij[here]
    return goal, math.atan2(-d_ij[0], d_ij[1])


@dataclass
class _Network:
    """Neuron activities on the lattice (padded by one obstacle ring) and their inputs."""

    activity: np.ndarray  # float (I+2, J+2)
    external: np.ndarray  # float (I+2, J+2): +E unvisited useful, 0 visited, −E obstacle
    kernel: np.ndarray  # 3×3 lateral weights
    visited: np.ndarray  # bool (N,)
    useful: np.ndarray  # bool (N,)
    cells: np.ndarray  # int (N, 2) padded lattice index of each node
    params: NeuralNetworkParams

    @classmethod
    def of(cls, nodes: LatticeNodes, params: NeuralNetworkParams, *, spacing_px: float):
        shape = (nodes.node_of.shape[0] + 2, nodes.node_of.shape[1] + 2)
        external = np.full(shape, -params.E)
        cells = nodes.ij + 1
        external[cells[:, 0], cells[:, 1]] = np.where(nodes.useful, params.E, 0.0)
        ortho, diag = params.mu / spacing_px, params.mu / (spacing_px * math.sqrt(2.0))
        kernel = np.array([[diag, ortho, diag], [ortho, 0.0, ortho], [diag, ortho, diag]])
        return cls(np.zeros(shape), external, kernel, ~nodes.useful, nodes.useful.copy(),
                   cells, params)

    def visit(self, node: int) -> None:
        self.visited[node] = True
        self.external[self.cells[node, 0], self.cells[node, 1]] = 0.0

    def unvisited_useful(self) -> np.ndarray:
        return self.useful & ~self.visited

    def activity_of(self, nodes: np.ndarray) -> np.ndarray:
        return self.activity[self.cells[nodes, 0], self.cells[nodes, 1]]

    def settle(self, max_sweeps: int) -> None:
        """Euler steps (ipa) or fixed-point sweeps to the equilibrium, warm-started, in place."""
        p = self.params
        excite, inhibit = np.maximum(self.external, 0), np.maximum(-self.external, 0)
        for _ in range(max_sweeps):
            lateral = cv2.filter2D(np.maximum(self.activity, 0), -1, self.kernel,
                                   borderType=cv2.BORDER_CONSTANT)
            drive = excite + lateral
            if p.euler_updates_per_move > 0:
                change = p.step_size * (-p.A * self.activity + (p.B - self.activity) * drive
                                        - (p.D + self.activity) * inhibit)
            else:
                change = (p.B * drive - p.D * inhibit) / (p.A + drive + inhibit) - self.activity
            self.activity += change
            if p.euler_updates_per_move == 0 and np.abs(change).max() < p.tolerance:
                break
