"""The paper's design and implementation parameters (Table ``tab:simulation_parameters`` of
``AUSLUN.tex``), defined once; every parameter class of the package takes its defaults from here.

Angles are given as the table gives them (degrees, ``_DEG``) and, for use inside the core, in
radians (``_RAD``).  Lengths in metres, times in seconds, rates per second.  Values that are
not in the table say where they come from.

Pure: imports only :mod:`math`.
"""

from __future__ import annotations

import math

# --- geometry and camera -----------------------------------------------------------------
#: p_u, the fixed-hover UAV position in the local level frame L (ENU), m
UAV_POSITION_M: tuple[float, float, float] = (0.0, 0.0, 7.5)
#: Delta theta_y, the search yaw span
YAW_SPAN_DEG = 180.0
YAW_SPAN_RAD = math.radians(YAW_SPAN_DEG)
#: a_img, image aspect ratio (width / height)
ASPECT_RATIO = 16.0 / 9.0
#: horizontal field of view limits of the pod's zoom lens (Sec. system, the 30x pod)
HFOV_MIN_DEG = 2.36
HFOV_MAX_DEG = 63.49
HFOV_MIN_RAD = math.radians(HFOV_MIN_DEG)
HFOV_MAX_RAD = math.radians(HFOV_MAX_DEG)

# --- search planning ---------------------------------------------------------------------
#: L_tar, nominal target length, m
TARGET_LENGTH_M = 10.0
#: gamma_w, minimum target width fraction of the image for detectability
MIN_WIDTH_FRACTION = 0.1
#: eta, pitch-ring overlap
RING_OVERLAP = 0.1
#: T_s, in-view time of a point during a sweep, s
IN_VIEW_TIME_S = 4.0

# --- detection and alignment -------------------------------------------------------------
#: w_t, target box width fraction band the zoom keeps while tracking
TARGET_BOX_BAND: tuple[float, float] = (0.10, 0.50)
#: w_v, USV box width fraction band
USV_BOX_BAND: tuple[float, float] = (0.08, 0.12)
#: tau_c, visual-confidence threshold
CONFIDENCE_MIN = 0.9
#: tau_a, image-centre alignment tolerance (normalised image coordinates)
CENTRE_TOLERANCE = 0.05

# --- ranging and estimation --------------------------------------------------------------
#: f_rho_l, f_rho_v, laser and datalink range update rate, Hz
RANGE_RATE_HZ = 1.0
#: q_rho_v, datalink range quantization step, m
DATALINK_QUANTIZATION_M = 10.0
#: sigma_rho, sigma_alpha, sigma_epsilon, sigma_h: measurement standard deviations
RANGE_SIGMA_M = 1.0
AZIMUTH_SIGMA_DEG = 0.71
ELEVATION_SIGMA_DEG = 0.71
AZIMUTH_SIGMA_RAD = math.radians(AZIMUTH_SIGMA_DEG)
ELEVATION_SIGMA_RAD = math.radians(ELEVATION_SIGMA_DEG)
ALTITUDE_SIGMA_M = 2.24
#: sigma_a, process acceleration of the constant-velocity model, m/s^2
ACCEL_SIGMA_M_S2 = 1.0
#: nominal datalink range (not in the table: the datalink's data sheet, ARCHITECTURE.md), m
DATALINK_RANGE_M = 4000.0

# --- vessel classes (not in the table: mission-file defaults, ``vessels`` section) ----------
#: the USV's top horizontal speed: a small survey USV, about 15 kn, m/s
USV_MAX_SPEED_M_S = 8.0
#: the non-cooperative target's largest drift or slow motion while it is searched for, m/s
TARGET_MAX_SPEED_M_S = 2.0
#: the USV's cruise speed when guided, which the intercept point assumes, m/s
USV_CRUISE_SPEED_M_S = 3.0

# --- supervision and recovery ------------------------------------------------------------
#: T_loss,t, target visual-loss timeout, s
TARGET_LOSS_TIMEOUT_S = 20.0
#: T_loss,v, USV visual-loss timeout, s
USV_LOSS_TIMEOUT_S = 5.0
#: kappa, FOV expansion factor of the recovery
FOV_EXPANSION = 1.5
#: T_scan, recovery scan period, s
RECOVERY_SCAN_PERIOD_S = 15.0
#: A_p dot, A_y dot: growth rates of the spiral's pitch and yaw envelopes
PITCH_ENVELOPE_RATE_DEG_S = 0.01
YAW_ENVELOPE_RATE_DEG_S = 0.033
PITCH_ENVELOPE_RATE_RAD_S = math.radians(PITCH_ENVELOPE_RATE_DEG_S)
YAW_ENVELOPE_RATE_RAD_S = math.radians(YAW_ENVELOPE_RATE_DEG_S)
#: theta dot max, recovery rate limit
RECOVERY_RATE_LIMIT_DEG_S = 10.0
RECOVERY_RATE_LIMIT_RAD_S = math.radians(RECOVERY_RATE_LIMIT_DEG_S)
