"""The template detector's parameters and its search region (:mod:`auslun_core.drivers.video.matching`
describes the search they set)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from auslun_core.observation import Detection, Identity
from auslun_core.params import ASPECT_RATIO


@dataclass(frozen=True)
class DetectorParams:
    """Template detector settings.

    Attributes:
        width_min_fraction, width_max_fraction: range of apparent widths searched (fraction of
            the image width).
        min_width_px: smallest apparent width searched in pixels, whatever the fraction says (a
            template narrower than this matches sea glint and whitecaps).
        scale_step: ratio of neighbouring widths on the coarse ladder.
        coarse_template_px: smallest template width in the coarse search image (px).
        coarse_level_max: the coarsest pyramid level searched (3: an eighth of the frame's
            width; a vessel half the frame wide is then still 80 px wide, 20 px high).
        coarse_score_min: NCC a coarse peak needs to become a candidate.
        coarse_peaks: peaks taken from each coarse correlation (per width and template).  5:
            with 3, a target 0.05 wide in sun glint scored 0.77 at the coarse level and came
            fourth behind a smaller vessel and two peaks on the horizon, and was missed (one frame
            in 40 at that width on seeds 6464, 31337 and 9191 of ``auslun bench vision``); the
            screening drops the extra peaks on glint at about the same frame rate.
        coarse_line_drop: a coarse peak whose score half its box width to the left and to the
            right is still within this of its own is a straight edge (the horizon), not a vessel,
            and no candidate (0: off).
        coarse_nms_width_ratio: coarse candidates suppress one another only when their widths
            are within this ratio (a vessel's detail does not hide the vessel).
        coarse_whole_width_ratio: a coarse candidate with no candidate of its identity this many
            times as wide over it brings the best such peak along (the whole vessel of a detail).
        screen_candidates_per_identity: a full-frame search takes this many coarse candidates
            per identity (and the whole vessels of their details) to the screening.
        screen_template_px, screen_steps, screen_score_min: the screening scores each coarse
            candidate with its template at twice the coarse resolution (at least this many px
            wide, at most ``refine_template_px``), at these steps of the refinement's width ladder
            (``refine_scale_step``), moves it to the best, and drops it below this score; per
            identity the best ``candidates_per_identity`` are refined.
        max_candidates: candidates refined per frame (full-frame search).
        candidates_per_identity: of those, at most this many per identity (the best screened
            candidates of each identity's templates; in a region of interest the best coarse
            peaks).
        roi_max_candidates, roi_candidates_per_identity: the same in a region of interest.  6
            and 3: with 4 and 2 a target 0.2 wide next to the USV lost its place to two target
            candidates on the USV and one of the USV's on the target, whose refinement at the
            USV's width gave a weak USV hit there (ROI tracking missed it in one frame of 40 at
            that width on seeds 2222, 4242 and 8675 of ``auslun bench vision``).
        refine_template_px: template width in the refinement window (px; never upsampled).
        refine_scale_step, refine_scale_span: width ratio between refinement steps, and the
            largest ratio searched either side of the candidate width.
        mask_background_dn: a template pixel within this grey-level distance (0..255) of the
            template's border colour is background (0: no mask, no neutral template, no masked
            check).
        min_contrast_dn: a hit whose box has a grey-level standard deviation below this (0..255)
            is dropped: NCC is blind to contrast, and finds vessels in the codec's blocks on a
            flat sky.
        coarse_neutral_identities: identities whose templates run in the coarse search and the
            screening with their background set to the vessel's mean grey instead of as they are
            (a vessel over haze, glint or the sky scores on its own pixels).
        coarse_plain_identities: identities whose templates run in the coarse search as they are
            (as well as neutral if they are in ``coarse_neutral_identities``): the water around a
            small vessel (the USV) is what tells it from glint at the coarse level.
        coarse_small_width_fraction, coarse_small_identities: below this width the coarse search
            runs only these identities' templates (the finest pyramid level is the costly one; a
            small other vessel is found by the target's templates and told apart in refinement,
            and has no details that a small template could take for a vessel).
        coarse_small_template_px: below ``coarse_small_width_fraction`` the coarse search runs
            on the coarsest level at which the template is still this wide (instead of
            ``coarse_template_px``).  24: a target 0.045-0.06 of the frame wide is then searched
            at half resolution (29-36 px, 7-9 rows) instead of a quarter (14-18 px, 4 rows),
            where in sun glint it scored 0.64 against the glint's 0.71 and was missed (seed 8675
            of ``auslun bench vision``); at half resolution it is the best peak by 0.19.
        masked_check_score_min: a refined winner at least this good (and below ``score_full``)
            is scored again with its template's background masked out.
        refine_once_overlap: a candidate overlapping a refined hit this much (over the union)
            at a width within 1.3 times is not refined again (1: every candidate refined).
        refine_others_score_min: the other templates are tried at a candidate only when its own
            template scores at least this there (each identity has candidates of its own).
        verify_score_min: a TARGET winner at least this good is checked against every other
            template over twice the refinement span, and below ``score_full`` tried at
            ``grow_factors`` times its width (it may be a part of the target), kept if that
            scores ``grow_score_gain`` better.
        part_check_margin_max: a confirmable target hit whose margin is below this is checked for
            being a part of a larger other vessel (the other templates at ``grow_factors`` times
            its width over it); the hits on other vessels' parts had margins near
            ``identity_margin``, the real targets' 0.25 and more.
        score_zero, score_full: NCC mapped to confidence 0 and 1.
        identity_margin: NCC margin over the best other identity below which the confidence
            is scaled down proportionally.
        margin_rescore_confidence_min: the rivals are scored again at a hit (plain and masked,
            at their own widths) only when its confidence before the margin's scaling is at least
            this; below, the margin comes from the refinement's scores (the hit cannot reach the
            supervisor's tau_c = 0.9 whatever its margin).
        nms_overlap: intersection over the smaller box's area above which the weaker box is suppressed.
        contained_width_ratio, contained_confidence_slack: a box mostly (60 %) inside a box this
            many times as wide, itself at confidence 0.5 or more and no more than the slack below
            the smaller box's, is a detail of that vessel and dropped (as is one inside a box of the
            same template at least 1.1 times as wide that scores within 0.01 of it); for a TARGET
            box inside another identity's box, the larger box's confidence is taken before the
            margin's scaling (its score: a vessel whose identity is close between two templates is
            still a vessel).
        detail_width_ratio, detail_confidence_slack: for a box mostly inside one at least this
            many times as wide the slack is this larger one.  3 and 0.3: a 41 px OTHER hit at
            confidence 1.0 on a USV's bow in sun glint (seed 5151 of ``auslun bench vision`` at
            width 0.3), inside the USV's box at 0.81 (the glint over its bow), was no detail by
            the 0.15 slack and counted as an identity confusion.
    """

    width_min_fraction: float = 0.045
    min_width_px: int = 40
    width_max_fraction: float = 0.6
    scale_step: float = 1.25
    coarse_template_px: int = 14
    coarse_level_max: int = 3
    coarse_score_min: float = 0.4
    coarse_peaks: int = 5
    coarse_line_drop: float = 0.25
    coarse_nms_width_ratio: float = 1.4
    coarse_whole_width_ratio: float = 1.5
    screen_candidates_per_identity: int = 10
    screen_template_px: int = 28
    screen_steps: tuple[int, ...] = (-4, -2, 0, 2, 4)
    screen_score_min: float = 0.45
    max_candidates: int = 16
    candidates_per_identity: int = 4
    roi_max_candidates: int = 6
    roi_candidates_per_identity: int = 3
    refine_template_px: int = 48
    refine_scale_step: float = 1.05
    refine_scale_span: float = 1.16
    mask_background_dn: float = 12.0
    min_contrast_dn: float = 5.0
    coarse_neutral_identities: tuple[Identity, ...] = (Identity.TARGET, Identity.USV)
    coarse_plain_identities: tuple[Identity, ...] = (Identity.USV, Identity.OTHER)
    coarse_small_width_fraction: float = 0.09
    coarse_small_template_px: int = 24
    coarse_small_identities: tuple[Identity, ...] = (Identity.TARGET, Identity.USV)
    masked_check_score_min: float = 0.5
    verify_score_min: float = 0.7
    grow_factors: tuple[float, ...] = (1.35, 1.7)
    grow_score_gain: float = 0.03
    refine_others_score_min: float = 0.6
    refine_once_overlap: float = 0.6
    part_check_margin_max: float = 0.2
    score_zero: float = 0.35
    score_full: float = 0.87
    identity_margin: float = 0.10
    margin_rescore_confidence_min: float = 0.8
    nms_overlap: float = 0.3
    contained_width_ratio: float = 1.5
    contained_confidence_slack: float = 0.15
    detail_width_ratio: float = 3.0
    detail_confidence_slack: float = 0.3

    def __post_init__(self) -> None:
        if not (0.0 < self.width_min_fraction < self.width_max_fraction <= 1.0):
            raise ValueError(f"width_min_fraction, width_max_fraction: need 0 < min < max <= 1, got "
                             f"{self.width_min_fraction!r}, {self.width_max_fraction!r}")
        for name in ("scale_step", "refine_scale_step", "refine_scale_span", "coarse_nms_width_ratio"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 1.0 < value < 2.0):
                raise ValueError(f"{name}: must be in (1, 2), got {value!r}")
        for name in ("coarse_template_px", "coarse_small_template_px", "refine_template_px", "max_candidates",
                     "candidates_per_identity",
                     "roi_max_candidates", "roi_candidates_per_identity", "coarse_peaks", "min_width_px",
                     "screen_candidates_per_identity", "screen_template_px"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name}: must be an integer >= 1, got {value!r}")
        if not (isinstance(self.coarse_level_max, int) and 0 <= self.coarse_level_max <= 8):
            raise ValueError(f"coarse_level_max: must be an integer 0-8, got {self.coarse_level_max!r}")
        if self.coarse_template_px < 4:
            raise ValueError(f"coarse_template_px: must be >= 4, got {self.coarse_template_px!r}")
        for name in ("coarse_score_min", "masked_check_score_min", "verify_score_min", "refine_others_score_min",
                     "refine_once_overlap", "grow_score_gain", "contained_confidence_slack",
                     "detail_confidence_slack", "score_zero", "score_full",
                     "identity_margin", "nms_overlap", "margin_rescore_confidence_min", "coarse_line_drop",
                     "screen_score_min", "part_check_margin_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name}: must be in [0, 1], got {value!r}")
        if not all(math.isfinite(f) and 1.0 < f <= 4.0 for f in self.grow_factors):
            raise ValueError(f"grow_factors: each must be in (1, 4], got {self.grow_factors!r}")
        if not (self.screen_steps and all(isinstance(j, int) and abs(j) <= 12 for j in self.screen_steps)):
            raise ValueError(f"screen_steps: need integers within +-12, got {self.screen_steps!r}")
        small = self.coarse_small_width_fraction
        if not (math.isfinite(small) and 0.0 <= small <= 1.0):
            raise ValueError(f"coarse_small_width_fraction: must be in [0, 1], got {small!r}")
        if not (math.isfinite(self.coarse_whole_width_ratio) and self.coarse_whole_width_ratio > 1.0):
            raise ValueError(f"coarse_whole_width_ratio: must be > 1, got {self.coarse_whole_width_ratio!r}")
        for name in ("contained_width_ratio", "detail_width_ratio"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 1.0):
                raise ValueError(f"{name}: must be > 1, got {getattr(self, name)!r}")
        if not (math.isfinite(self.min_contrast_dn) and 0.0 <= self.min_contrast_dn <= 128.0):
            raise ValueError(f"min_contrast_dn: must be in [0, 128], got {self.min_contrast_dn!r}")
        if not (math.isfinite(self.mask_background_dn) and 0.0 <= self.mask_background_dn <= 255.0):
            raise ValueError(f"mask_background_dn: must be in [0, 255], got {self.mask_background_dn!r}")
        if self.score_full <= self.score_zero:
            raise ValueError(f"score_full: must exceed score_zero, got {self.score_full!r} <= {self.score_zero!r}")


@dataclass(frozen=True)
class Roi:
    """A search region in normalised image coordinates and the apparent widths expected there."""

    u_min: float
    u_max: float
    v_min: float
    v_max: float
    width_min: float
    width_max: float

    def __post_init__(self) -> None:
        if not (self.u_min < self.u_max and self.v_min < self.v_max):
            raise ValueError(f"roi: need u_min < u_max and v_min < v_max, got {self!r}")
        if not (0.0 < self.width_min <= self.width_max):
            raise ValueError(f"roi: need 0 < width_min <= width_max, got {self.width_min!r}, {self.width_max!r}")

    @classmethod
    def around(cls, det: Detection, *, aspect_ratio: float = ASPECT_RATIO, grow: float = 1.0,
               width_ratio: float = 1.3) -> Roi:
        """Window around a previous detection for tracking: the box plus ``grow`` box widths on
        each side (horizontally; the same pixel margin vertically), widths within ``width_ratio``."""
        half_u = det.width * (0.5 + grow)
        half_v = half_u * aspect_ratio
        return cls(det.u - half_u, det.u + half_u, det.v - half_v, det.v + half_v,
                   det.width / width_ratio, det.width * width_ratio)


__all__ = ["DetectorParams", "Roi"]
