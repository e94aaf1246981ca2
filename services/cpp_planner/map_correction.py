"""ipa's map correction: drop free slivers thinner than a few pixels, keep one free component.

Source: ipa_room_exploration, ``RoomExplorationServer::exploreRoom`` step 2 (Bormann et al.,
ICRA 2018; research notes ../shared/research/ipa_and_houseexpo.md §3): the free space is eroded
and then dilated with ``map_correction_closing_neighborhood_size`` iterations (default 2) of a
3×3 kernel, then only the largest 8-connected free component is kept
(``removeUnconnectedRoomParts``). On scanned maps this removes the 1-px free lines and specks
outside the rooms that would otherwise count as free space to cover.

Deviation from ipa: when a pixel to keep is given (the robot's start) and it is free after the
opening, its component is kept instead of the largest one, so a robot in a small room still gets
a plan for the room it stands in (ipa's inputs are single rooms, where the two agree).

Switchable: ``closing_neighborhood_size = 0`` returns the free space unchanged. The benchmark and
``covnav plan`` apply it by default (``--map-correction``); the planner service applies it when
the request's params hold ``map_correction_closing_neighborhood_size`` (see ``problem.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class MapCorrectionParams:
    closing_neighborhood_size: int = 2  # ipa's map_correction_closing_neighborhood_size; 0 = off


def correct_free_space(
    free: np.ndarray, *, closing_neighborhood_size: int = MapCorrectionParams.closing_neighborhood_size,
    keep_rc: tuple[float, float] | None = None,
) -> np.ndarray:
    """bool (H, W): ``free`` opened by ``closing_neighborhood_size`` 3×3 iterations, one component.

    The component kept is the one holding ``keep_rc`` when that pixel is free after the opening,
    else the largest. Returns a copy of ``free`` when the size is 0; an all-False mask when
    nothing survives the opening.
    """
    free = np.asarray(free, bool)
    if closing_neighborhood_size < 0:
        raise ValueError(f"closing_neighborhood_size must be ≥ 0, got {closing_neighborhood_size}")
    if closing_neighborhood_size == 0:
        return free.copy()
    kernel = np.ones((3, 3), np.uint8)
    eroded = cv2.erode(free.astype(np.uint8), kernel, iterations=closing_neighborhood_size)
    opened = np.asarray(cv2.dilate(eroded, kernel, iterations=closing_neighborhood_size) > 0)
    opened &= free  # an opening is a subset of its input; this guards the image border
    return _one_component(opened, keep_rc=keep_rc)


def _one_component(mask: np.ndarray, *, keep_rc: tuple[float, float] | None) -> np.ndarray:
    """The 8-connected component of ``mask`` at ``keep_rc`` if it is in the mask, else the largest."""
    n_labels, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    if n_labels <= 1:
        return np.zeros_like(mask)
    if keep_rc is not None:
        r, c = (int(round(v)) for v in keep_rc)
        if 0 <= r < mask.shape[0] and 0 <= c < mask.shape[1] and mask[r, c]:
            return labels == labels[r, c]
    sizes = np.bincount(labels[mask])
    return labels == int(np.argmax(sizes))
