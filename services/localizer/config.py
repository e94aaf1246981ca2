"""localizer service configuration: every service-level default in one place.

The particle filter's own parameters (particles, alphas, sensor model) keep their defaults in
``services.localizer.amcl.config.AmclConfig``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from common.config import option
from services.localizer.amcl import AmclConfig

METHODS = ("ground_truth", "amcl", "odometry")
# env overrides of the kidnap-recovery profile (see LocalizerConfig's amcl_* comment)
RECOVERY_PROFILE = {"COVNAV_LOCALIZER_AMCL_UPDATE_MIN_D_M": "0.15",
                    "COVNAV_LOCALIZER_AMCL_UPDATE_MIN_A_RAD": "0.1",
                    "COVNAV_LOCALIZER_AMCL_RECOVERY_ALPHA_SLOW": "0.01",
                    "COVNAV_LOCALIZER_AMCL_RECOVERY_ALPHA_FAST": "0.3",
                    "COVNAV_LOCALIZER_AMCL_INJECTION_CANDIDATES": "100",
                    "COVNAV_LOCALIZER_AMCL_INJECTION_REFINE": "20",
                    "COVNAV_LOCALIZER_AMCL_INJECTION_MIN_P": "0.1"}



@dataclass(frozen=True)
class LocalizerConfig:
    method: str = option("ground_truth", "ground_truth: republish the sim's true pose (baseline); "
                                       "amcl: particle filter on odom + perception/scan + map; "
                                       "odometry: dead reckoning from the initial pose")
    position_std_m: float = option(0.01, "ground_truth: std-dev reported in the covariance [m]")
    yaw_std_rad: float = option(0.01, "ground_truth: std-dev reported in the covariance [rad]")
    # amcl / odometry: where the belief starts (indoor_square's start pose; the sim world yaml's `start`)
    initial_x_m: float = option(1.0, "amcl: initial pose x, map frame [m]")
    initial_y_m: float = option(1.0, "amcl: initial pose y, map frame [m]")
    initial_yaw_rad: float = option(0.0, "amcl: initial pose yaw, map frame [rad]")
    initial_std_xy_m: float = option(0.2, "amcl: initial pose std-dev in x and y [m]")
    initial_std_yaw_rad: float = option(0.1, "amcl: initial pose std-dev in yaw [rad]")
    init_from_ground_truth: bool = option(False, "amcl: take the initial pose from the first "
                                               "sim/ground_truth message instead (evaluation)")
    start_global: bool = option(False, "amcl: start with global localisation (no initial pose)")
    seed: int = option(0, "amcl: seed of the particle filter's random generator")
    max_odom_gap_s: float = option(0.1, "amcl: reject a scan with no odometry this close [sim s]")
    odom_history_s: float = option(2.0, "amcl: odometry kept to match scan stamps [sim s]")
    pose_at_odom_rate: bool = option(True, "amcl: publish the pose at every odometry sample "
                                         "(map_from_odom ∘ odom), not only once per scan")
    # amcl_<name> overrides AmclConfig.<name> (whose defaults are Nav2's). Tuned here to the
    # simulator's skid-steer odometry (1 % noise, 1 % yaw slip): Nav2's alphas of 0.2 spread the
    # particles by ~9 cm per 0.2 rad of on-the-spot turning (α4), and coverage turns a lot.
    amcl_alpha1: float = option(0.05, "amcl: rotation noise from rotation (Nav2 0.2)")
    amcl_alpha2: float = option(0.05, "amcl: rotation noise from translation (Nav2 0.2)")
    amcl_alpha3: float = option(0.05, "amcl: translation noise from translation (Nav2 0.2)")
    amcl_alpha4: float = option(0.01, "amcl: translation noise from rotation (Nav2 0.2)")
    amcl_sigma_hit_m: float = option(0.1, "amcl: likelihood-field std-dev [m] (Nav2 0.2)")
    amcl_max_beams: int = option(60, "amcl: beams used per update (Nav2 60)")
    # Kidnap-recovery profile (RECOVERY_PROFILE above; docs/results_localizer.md, 2026-12-15,
    # live benches paced so every scan is filtered): outdoors 14/14 kidnaps recovered within
    # 10 s (these defaults 1/14) and the drives tracked as well as with these defaults, but in
    # indoor_square's full coverage missions it made false relocalisations to the symmetric
    # room's mirror poses (max error 4.5 m, mean 2.8-6.7 cm) that these defaults do not
    # (mean 0.8 cm, max 4.8 cm). Tracking in missions comes first, so the defaults stay.
    amcl_update_min_d_m: float = option(0.25, "amcl: filter after this much travel [m] (Nav2)")
    amcl_update_min_a_rad: float = option(0.2, "amcl: filter after this much turn [rad] (Nav2)")
    amcl_recovery_alpha_slow: float = option(0.001, "amcl: long-term likelihood average rate")
    amcl_recovery_alpha_fast: float = option(0.1, "amcl: short-term likelihood average rate")
    amcl_injection_candidates: int = option(0, "amcl: scored uniform candidates per injected "
                                               "particle (0 = uniform injection as AMCL)")
    amcl_injection_refine: int = option(0, "amcl: jittered copies that refine each injected "
                                           "candidate against the scan (0 = off)")
    amcl_injection_min_p: float = option(0.0, "amcl: inject only when 1 - w_fast/w_slow "
                                             "exceeds this (0 = whenever positive, as AMCL)")
    amcl_global_candidates: int = option(100_000, "amcl: global localisation keeps the best "
                                                  "max_particles of this many scored candidates")

    def amcl(self) -> AmclConfig:
        """The particle filter's parameters: AmclConfig defaults with the amcl_* overrides."""
        prefix = "amcl_"
        return AmclConfig(**{f.name[len(prefix):]: getattr(self, f.name)
                             for f in dataclasses.fields(self) if f.name.startswith(prefix)})

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown localizer method {self.method!r} ({', '.join(METHODS)})")
        if min(self.initial_std_xy_m, self.initial_std_yaw_rad) < 0:
            raise ValueError("initial std-devs must be >= 0")
        if not 0 < self.max_odom_gap_s < self.odom_history_s:
            raise ValueError("need 0 < max_odom_gap_s < odom_history_s")
        if self.init_from_ground_truth and self.start_global:
            raise ValueError("init_from_ground_truth and start_global exclude each other")
        self.amcl()  # AmclConfig validates the overrides
