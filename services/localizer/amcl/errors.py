"""Typed failures of the particle filter. An ``AmclInputError`` leaves the filter unchanged."""

from __future__ import annotations


class AmclError(Exception):
    """Base of every particle-filter failure."""


class AmclInputError(AmclError, ValueError):
    """Input rejected; the filter's state is exactly as before the call."""


class ScanInputError(AmclInputError):
    """Scan points/ranges with NaN or inf, wrong shape, or ranges not matching their angles."""


class OdometryInputError(AmclInputError):
    """Odometry pose that is not three finite numbers."""


class StampError(AmclInputError):
    """A stamp that is not finite or goes backwards in time."""


class InitialPoseError(AmclInputError):
    """Initial pose outside the map, or a covariance that is not a 3×3 PSD matrix."""


class NotInitialisedError(AmclError):
    """update() before initialise() or global_localise()."""
