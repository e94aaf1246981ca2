"""AMCL-class particle filter: likelihood field, odometry motion model, KLD, recovery.

Entry point: ``ParticleFilter(occ_map, AmclConfig(), np.random.default_rng(seed))``.
"""

from services.localizer.amcl.config import AmclConfig
from services.localizer.amcl.errors import (
    AmclError,
    AmclInputError,
    InitialPoseError,
    NotInitialisedError,
    OdometryInputError,
    ScanInputError,
    StampError,
)
from services.localizer.amcl.estimate import Estimate
from services.localizer.amcl.particle_filter import ParticleFilter, points_from_ranges

__all__ = [
    "AmclConfig",
    "AmclError",
    "AmclInputError",
    "Estimate",
    "InitialPoseError",
    "NotInitialisedError",
    "OdometryInputError",
    "ParticleFilter",
    "ScanInputError",
    "StampError",
    "points_from_ranges",
]
