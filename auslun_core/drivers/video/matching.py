"""Vessel detector on camera frames: multi-scale template matching by normalized cross-correlation.

The operator's target image template (and the USV's own template, and optionally templates of
other vessels) are matched with ``cv2.matchTemplate(..., TM_CCOEFF_NORMED)`` over a ladder of
apparent widths (fraction of the image width), coarse to fine, on 8-bit grayscale:

1. **Coarse search.**  The frame is reduced to an image pyramid (``cv2.pyrDown``; level k is
   2^-k of the frame).  Each width of a geometric ladder (``scale_step``) is searched on the
   coarsest level at which the template is still ``coarse_template_px`` wide (a small vessel's
   ``coarse_small_template_px``: at a quarter resolution it has four rows, glint as many), but never coarser
   than ``coarse_level_max``, so a large vessel (the final approach, half the frame wide) keeps
   enough rows to be told from another, while every width costs about the same correlation.
   On the full frame the correlations run by FFT (:class:`SpectralImage`: one transform per
   level, the templates' spectra cached, the windows' deviations shared per template size).
   Below ``coarse_small_width_fraction`` only the target's and the USV's templates run (the
   finest level is the costly one).  The target's and the USV's templates run with their flat
   background set to the vessel's mean grey ("neutral", ``coarse_neutral_identities``), so a
   vessel over haze, in sun glint or against the sky, whose surroundings do not look like the
   template's water, still becomes a candidate; the USV's also as they are
   (``coarse_plain_identities``: the water around a small boat tells it from glint).
   Local maxima above ``coarse_score_min`` become candidates, but not a straight edge (the
   horizon), which scores within ``coarse_line_drop`` of its peak half a box to both sides.  Per
   identity the best candidates survive non-maximum suppression (over the union, and only among
   similar widths, so a vessel's detail does not hide the vessel), then the best of every octave
   of width not represented yet (many strong small matches on whitecaps or on details cannot
   take the place of a large vessel's candidate), and with each candidate the best one at least
   ``coarse_whole_width_ratio`` times as wide over it (the whole vessel of a detail).
2. **Screening** (full frame).  ``screen_candidates_per_identity`` such candidates per identity
   are scored again with the template they came from at twice the coarse resolution, at
   ``screen_steps`` of the refinement's width ladder, moved to the best place and width and
   dropped below ``screen_score_min``; per identity the best ``candidates_per_identity`` go on,
   the identities taking turns up to ``max_candidates`` (a frame full of other vessels cannot
   crowd out the target's).  In a region of interest the coarse candidates go on directly.
3. **Refinement.**  Each vessel once (a candidate on a hit that is confirmable and sure of its
   identity is skipped, :meth:`TemplateDetector._settled`).  Around each candidate a window is
   resampled from the nearest finer pyramid level so the template is about
   ``refine_template_px`` wide.  The candidate's own template climbs its width ladder
   (``refine_scale_step``) from the candidate's width to the best step (at most twice
   ``refine_scale_span`` away); the other templates are scored at that width,
   and at its neighbours those within twice ``identity_margin`` of the best; a TARGET winner is
   checked against every other template over twice the span (another vessel's template fits it
   best at a width of its own aspect ratio).  Two identities within ``identity_margin`` on a
   vessel seen at half its resolution or less are decided again at twice the resolution.  The
   peak is located to sub-pixel by a parabola through the score map.
4. **Masked check.**  Where a template has a flat background (an operator's crop over open
   water; the renderer's templates), that background is masked out when an imperfect winner is
   scored again near its peak, so a vessel on the horizon (sky behind its superstructure) or
   over glint scores on its own pixels; an imperfect TARGET winner is also tried at 1.35 and 1.7
   times its width (it may be the target's hull alone).
5. **Margin.**  A hit that can be confirmed (confidence before the margin's scaling at least
   ``margin_rescore_confidence_min``) has its rivals scored again near it, plain and masked as
   it was; a confirmable TARGET hit is also checked for being a part of a larger other vessel
   (the other templates at ``grow_factors`` times its width over it).  Other hits take their
   margin from the refinement's scores.
6. **Decision.**  A box mostly inside a larger, about as confident box is a detail of that
   vessel and dropped (a target box inside another identity's by that box's score, before the
   margin's scaling, so that a large vessel of an uncertain identity still explains the target
   template's claim on a part of it), as is the narrower of two hits of one template on one
   vessel; then non-maximum suppression, most confident first.  The score s is mapped to a
   confidence c = clip((s - score_zero) / (score_full - score_zero), 0, 1), scaled down when
   the margin over the best other identity at the same place is below ``identity_margin``
   (ranked by score, a hit in doubt of its identity suppressed a sure one of the same target at
   another width: seed 1029).

Outputs are :class:`~auslun_core.observation.Detection`: box centre ``u`` right / ``v`` down
in [-1, 1], width as a fraction of the image width.  A region of interest (:class:`Roi`, e.g.
:meth:`Roi.around` the last detection) restricts the search window, the width range and the
number of candidates, which is the tracking mode.  Aims and figures on H.264 frames:
``auslun bench vision``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from auslun_core.drivers.video.match_params import DetectorParams, Roi
from auslun_core.drivers.video.match_parts import (
    Hit,
    ImageF32,
    ImageU8,
    Pyramid,
    SpectralImage,
    Template,
    background_mask,
    box_overlap,
    nms,
    subpixel,
    to_gray,
)
from auslun_core.observation import Detection, Identity

log = logging.getLogger(__name__)



class TemplateDetector:
    """Multi-scale NCC template detector (module docstring).

    Args:
        templates: template images (BGR or grayscale) per identity; several per identity are
            allowed (e.g. several kinds of other vessels).  TARGET is required.
        params: search settings.
    """

    def __init__(self, templates: Mapping[Identity, NDArray[np.generic] | Sequence[NDArray[np.generic]]],
                 params: DetectorParams | None = None) -> None:
        self.params = params or DetectorParams()
        self._templates: list[Template] = []
        for identity, imgs in templates.items():
            seq = [imgs] if isinstance(imgs, np.ndarray) else list(imgs)
            for img in seq:
                g = to_gray(img).astype(np.float32)
                if g.shape[0] < 4 or g.shape[1] < 4 or float(g.std()) < 1.0:
                    raise ValueError(f"templates[{Identity(identity).value}]: need an image of at least 4x4 px "
                                     f"with some contrast, got shape {g.shape}")
                mask = background_mask(g, self.params.mask_background_dn)
                neutral = None
                if mask is not None and Identity(identity) in self.params.coarse_neutral_identities:
                    # the flat background at the vessel's mean grey: it adds nothing to the
                    # correlation, so a sky or haze behind the vessel does not count against it
                    neutral = np.where(mask > 0.5, g, float(g[mask > 0.5].mean())).astype(np.float32)
                self._templates.append(Template(Identity(identity), g, mask, neutral))
        if not any(t.identity is Identity.TARGET for t in self._templates):
            raise ValueError("templates: a TARGET template is required")
        # the coarse search runs the neutral-background version of the templates of
        # ``coarse_neutral_identities`` and those of ``coarse_plain_identities`` (and any without
        # a neutral version) as they are (module docstring)
        plain = self.params.coarse_plain_identities
        self._coarse_templates = [(k, False) for k, t in enumerate(self._templates)
                                  if t.neutral is None or t.identity in plain]
        self._coarse_templates += [(k, True) for k, t in enumerate(self._templates) if t.neutral is not None]
        self._cache: dict[tuple[int, int, int, bool], tuple[ImageU8, ImageU8 | None]] = {}
        self._spectra: dict[tuple[int, int, int, bool, int, int], tuple[ImageF32, float]] = {}

    # ------------------------------------------------------------------ public
    def detect(self, frame_bgr: NDArray[np.generic], roi: Roi | None = None) -> tuple[Detection, ...]:
        """Detections on one frame (BGR or grayscale), best first.

        Args:
            frame_bgr: the camera frame.
            roi: search only this region and width range (tracking mode); None: the whole frame
                over the parameters' width range.
        """
        p = self.params
        H, W = frame_bgr.shape[:2]
        w_lo, w_hi = p.width_min_fraction, p.width_max_fraction
        x_off = y_off = 0
        per_identity, max_candidates = p.candidates_per_identity, p.max_candidates
        if roi is not None:
            w_lo, w_hi = roi.width_min, roi.width_max
            per_identity, max_candidates = p.roi_candidates_per_identity, p.roi_max_candidates
            min_aspect = min(t.aspect for t in self._templates)
            mx = 0.5 * w_hi * W
            my = mx / min_aspect
            x0 = max(0, math.floor((roi.u_min + 1.0) * 0.5 * W - mx))
            x1 = min(W, math.ceil((roi.u_max + 1.0) * 0.5 * W + mx))
            y0 = max(0, math.floor((roi.v_min + 1.0) * 0.5 * H - my))
            y1 = min(H, math.ceil((roi.v_max + 1.0) * 0.5 * H + my))
            if x1 - x0 < 8 or y1 - y0 < 8:
                return ()
            frame_bgr = frame_bgr[y0:y1, x0:x1]
            x_off, y_off = x0, y0
        w_lo = max(w_lo, p.min_width_px / W)  # fewer pixels than this cannot tell a vessel from glint
        if w_lo >= w_hi:
            return ()
        pyramid = Pyramid(to_gray(frame_bgr))
        if roi is None:
            # many coarse candidates, screened at twice the coarse resolution, the best refined
            ranked = self._coarse(pyramid, W, w_lo, w_hi, p.screen_candidates_per_identity, fft=True)
            ranked = [self._screen(pyramid, lst)[:per_identity] for lst in ranked]
        else:
            ranked = self._coarse(pyramid, W, w_lo, w_hi, per_identity)
        # every identity's best first, then every identity's second best, ...: a frame full of
        # strong matches of one identity cannot take the others' places
        candidates = [lst[i] for i in range(max(map(len, ranked), default=0)) for lst in ranked
                      if i < len(lst)]
        hits: list[Hit] = []
        found_by: list[Identity] = []  # the identity of the candidate each hit was refined from
        refined = 0
        for c in candidates:
            if refined >= max_candidates:
                break
            ident = self._templates[c.template].identity
            if self._settled(c, ident, hits, found_by):
                continue  # a candidate on a vessel already refined does not take another's place
            refined += 1
            h = self._refine(pyramid, c, screened=roi is None)
            if h is not None:
                hits.append(h)
                found_by.append(ident)
        hits = self._decided(hits, max_candidates)
        out = []
        for h in hits:
            out.append(Detection(identity=self._templates[h.template].identity, confidence=self._confidence(h),
                                 u=(h.cx + x_off + 0.5) / W * 2.0 - 1.0, v=(h.cy + y_off + 0.5) / H * 2.0 - 1.0,
                                 width=h.w / W))
        out.sort(key=lambda d: -d.confidence)
        return tuple(out)

    def _decided(self, hits: list[Hit], keep: int) -> list[Hit]:
        """The refined hits that are reported (step 6): those that are no detail of a larger
        vessel (:meth:`_explained`), then non-maximum suppression, best confidence first (the
        margin's scaling included: a hit in doubt of its identity does not suppress a sure one
        of the same vessel at another width), then best score."""
        kept = sorted(self._explained(hits), key=lambda h: (-self._confidence(h), -h.score))
        return nms(kept, self.params.nms_overlap, keep, ordered=True)

    def _settled(self, c: Hit, ident: Identity, hits: Sequence[Hit], found_by: Sequence[Identity]) -> bool:
        """Whether candidate ``c`` (of identity ``ident``) lies on a vessel already refined (``hits``, each refined from
        a candidate of identity ``found_by``): a vessel is refined once, since every identity is
        scored there whichever found it.  But only the candidate's own template climbs its width
        ladder, so a hit refined from another identity's candidate settles the place only when
        it can be confirmed (``margin_rescore_confidence_min``), and no hit whose identity is in
        doubt does (its margin below ``identity_margin``: at another width of the same vessel
        the margin was twice as large, and a weak USV hit on a target next to the USV took the
        target's place in a region of interest)."""
        p = self.params
        return any(box_overlap(c, h, union=True) >= p.refine_once_overlap and max(c.w, h.w) < 1.3 * min(c.w, h.w)
                   and h.margin >= p.identity_margin
                   and (by is ident or self._unscaled_confidence(h) >= p.margin_rescore_confidence_min)
                   for h, by in zip(hits, found_by, strict=True))

    def _unscaled_confidence(self, h: Hit) -> float:
        """A hit's score mapped linearly to [0, 1] (its confidence before the margin's scaling)."""
        p = self.params
        return float(np.clip((h.score - p.score_zero) / (p.score_full - p.score_zero), 0.0, 1.0))

    def _confidence(self, h: Hit) -> float:
        """Confidence of a hit: its score mapped linearly, scaled down by a small identity margin."""
        p = self.params
        conf = self._unscaled_confidence(h)
        if h.margin < p.identity_margin:
            conf *= max(h.margin, 0.0) / p.identity_margin
        return conf

    def _explained(self, hits: list[Hit]) -> list[Hit]:
        """The hits that are not a detail of a larger vessel: a box mostly (60 %) inside a box at
        least ``contained_width_ratio`` times as wide is dropped when the larger one is about as
        confident (at least 0.5, and at most ``contained_confidence_slack`` below it, or
        ``detail_confidence_slack`` for a box ``detail_width_ratio`` times as wide): a hull or a
        superstructure alone matches a small template well.  A TARGET box inside a larger box of
        another identity is judged against that box's score (its confidence before the margin's
        scaling): a large vessel whose identity is close between two templates (a small margin)
        is still a vessel, and the target's template claiming a part of it is no target."""
        p = self.params
        conf = [self._confidence(h) for h in hits]
        unscaled = [self._unscaled_confidence(h) for h in hits]
        ids = [self._templates[h.template].identity for h in hits]

        def explains(b: Hit, j: int, a: Hit, i: int) -> bool:
            if b.w < 1.1 * a.w or box_overlap(a, b) < 0.6:
                return False
            if b.template == a.template and b.score >= a.score - 0.01:
                return True  # the same vessel at two widths, as good: the whole, not a part of it
            if b.w < p.contained_width_ratio * a.w:
                return False
            # a target claim inside another vessel's box: that box by its score
            big = unscaled[j] if ids[i] is Identity.TARGET and ids[j] is not Identity.TARGET else conf[j]
            slack = p.detail_confidence_slack if b.w >= p.detail_width_ratio * a.w else p.contained_confidence_slack
            return big >= max(0.5, conf[i] - slack)

        return [a for i, a in enumerate(hits) if not any(explains(b, j, a, i) for j, b in enumerate(hits))]

    # ------------------------------------------------------------------ stages
    def _scaled(self, k: int, width_px: int, neutral: bool = False) -> tuple[ImageU8, ImageU8 | None]:
        """Template ``k`` (or its neutral-background version) resized to ``width_px`` wide, and
        its mask at that size (cached)."""
        t = self._templates[k]
        h_px = max(3, round(width_px / t.aspect))
        key = (k, width_px, h_px, neutral)
        got = self._cache.get(key)
        if got is None:
            interp = cv2.INTER_AREA if width_px < t.gray.shape[1] else cv2.INTER_LINEAR
            src = t.neutral if neutral and t.neutral is not None else t.gray
            img: ImageU8 = np.clip(cv2.resize(src, (width_px, h_px), interpolation=interp) + 0.5, 0, 255)
            mask: ImageU8 | None = None
            if t.mask is not None:
                mask = (cv2.resize(t.mask, (width_px, h_px), interpolation=cv2.INTER_AREA) > 0.5).astype(np.uint8)
                if mask.min() == mask.max():
                    mask = None
            got = (img.astype(np.uint8), mask)
            if len(self._cache) < 4096:
                self._cache[key] = got
        return got

    def _coarse(self, pyramid: Pyramid, frame_w: int, w_lo: float, w_hi: float, per_identity: int,
                fft: bool = False) -> list[list[Hit]]:
        """Candidates of the coarse search per identity, best first (module docstring); ``fft``: the correlations by FFT
        (:class:`SpectralImage`; the full frame, whose levels keep their sizes from frame to frame,
        so that the templates' spectra are reused)."""
        p = self.params
        n = max(1, math.ceil(math.log(w_hi / w_lo) / math.log(p.scale_step)) + 1)
        widths = [w_lo * (w_hi / w_lo) ** (i / max(1, n - 1)) for i in range(n)]
        hits: list[Hit] = []
        spectral: dict[int, SpectralImage] = {}
        for w in widths:
            w_px = w * frame_w
            small = w < p.coarse_small_width_fraction
            least_px = p.coarse_small_template_px if small else p.coarse_template_px
            want = max(0, math.floor(math.log2(w_px / least_px))) if w_px > least_px else 0
            want = min(want, p.coarse_level_max)  # a large vessel keeps enough rows to tell
            img, level = pyramid.level(want)
            s = 0.5**level
            tw = max(4, round(w_px * s))
            for k, neutral in self._coarse_templates:
                if small and self._templates[k].identity not in p.coarse_small_identities:
                    continue
                tpl, _ = self._scaled(k, tw, neutral=neutral)
                th = tpl.shape[0]
                if tw >= img.shape[1] or th >= img.shape[0]:
                    continue
                if fft:
                    # one transform of the level for all its templates and widths, the templates'
                    # spectra cached: the same scores as matchTemplate at a fraction of the cost
                    lv = spectral.get(level)
                    if lv is None:
                        lv = spectral[level] = SpectralImage(img)
                    key = (k, tw, th, neutral, *lv.dft_shape)
                    got = self._spectra.get(key)
                    if got is None:
                        got = lv.template_spectrum(tpl)
                        if len(self._spectra) < 1024:
                            self._spectra[key] = got
                    res = lv.ncc(got[0], got[1], tw, th)
                else:
                    res = cv2.matchTemplate(img, tpl, cv2.TM_CCOEFF_NORMED)
                hits.extend(self._peaks(res, tw, th, s, k, neutral))
        # over the union and among similar widths only: a strong partial match at a smaller width
        # (a vessel's detail) must not suppress the candidate at the vessel's own width;
        # per identity: a scene full of other vessels must not crowd the target's candidates out
        # then the best candidate of each octave of width that has none yet, so that many strong
        # small matches (clutter, vessels' details) cannot take the place of a large vessel's one
        ranked: list[list[Hit]] = []
        for ident in dict.fromkeys(t.identity for t in self._templates):
            mine = [h for h in hits if self._templates[h.template].identity is ident]
            kept = nms(mine, p.nms_overlap, per_identity, union=True, width_ratio=p.coarse_nms_width_ratio)

            def octave(h: Hit) -> int:
                return math.floor(math.log2(h.w / (w_lo * frame_w)) + 1e-9)

            have = {octave(h) for h in kept}
            for h in sorted(mine, key=lambda x: -x.score):
                if octave(h) not in have and all(box_overlap(h, k, True) <= p.nms_overlap for k in kept):
                    kept.append(h)
                    have.add(octave(h))
            # the whole vessel of a detail: for each candidate the best one of its identity at
            # least coarse_whole_width_ratio times as wide over it, when no candidate of about
            # that width is there yet (a hull or a superstructure can outscore the vessel at the
            # coarse level)
            with_whole: list[Hit] = []
            for small in kept:
                with_whole.append(small)
                if any(k.w >= p.coarse_whole_width_ratio * small.w and box_overlap(small, k) >= 0.5 for k in kept):
                    continue
                whole = next((h for h in sorted(mine, key=lambda x: -x.score)
                              if h.w >= p.coarse_whole_width_ratio * small.w and box_overlap(small, h) >= 0.5
                              and all(max(h.w, k.w) >= p.coarse_whole_width_ratio * min(h.w, k.w)
                                      or box_overlap(h, k, True) <= p.nms_overlap for k in kept)), None)
                if whole is not None and whole not in with_whole:
                    with_whole.append(whole)  # right after its detail, ahead of weaker candidates
            ranked.append(with_whole)
        return ranked

    def _screen(self, pyramid: Pyramid, cands: list[Hit]) -> list[Hit]:
        """Coarse candidates of one identity rescored with the template they came from (plain
        or neutral) at twice the coarse resolution (at least ``screen_template_px`` wide, at most
        ``refine_template_px``) at ``screen_steps`` of the refinement's width ladder, moved to the
        best place and width, best
        first; those below ``screen_score_min`` dropped, and flat patches (below
        ``min_contrast_dn``: five candidates on a plain sky came before a target on the horizon,
        seed 6021 at width 0.3).  Glint, whitecaps and a vessel's
        details that pass at the coarse level's few pixels mostly fail here, where a vessel
        keeps its score, so the costly refinement gets the candidates that matter."""
        p = self.params
        scored: list[tuple[float, Hit]] = []
        for c in cands:
            # twice the coarse level's resolution (a quarter of the width on the coarsest level)
            px = min(p.refine_template_px, max(p.screen_template_px, round(c.w / 4)))
            win = self._window(pyramid, c, px, span=p.refine_scale_step ** max(map(abs, p.screen_steps)))
            if win is None:
                continue
            got = [h for j in p.screen_steps if (h := win.match(c.template, j, masked=False, neutral=c.neutral))]
            best = max(got, key=lambda h: h.score, default=None)
            # a flat patch (the sky, the codec's blocks on it) is no vessel, whatever its NCC: it
            # would take the place of a vessel's candidate, to be dropped after its refinement
            if best is not None and best.score >= p.screen_score_min and win.box_std_dn(best) >= p.min_contrast_dn:
                # the refinement starts from the screened place and width
                scored.append((best.score, Hit(c.score, best.cx, best.cy, best.w, best.h, c.template,
                                               neutral=c.neutral)))
        scored.sort(key=lambda sc: -sc[0])
        return [c for _, c in scored]

    def _peaks(self, res: ImageF32, tw: int, th: int, s: float, k: int, neutral: bool = False) -> list[Hit]:
        """Up to ``coarse_peaks`` peaks of ``res`` above ``coarse_score_min``, each blanking a box-sized area."""
        p = self.params
        out: list[Hit] = []
        for _ in range(3 * p.coarse_peaks):
            if len(out) >= p.coarse_peaks:
                break
            _, score, _, (x, y) = cv2.minMaxLoc(res)
            if score < p.coarse_score_min:
                break
            if p.coarse_line_drop > 0.0:
                # a straight edge (the horizon) scores about as well half a box to either side
                # (sides already blanked do not count); a vessel does not: no candidate, the
                # area blanked
                half = max(1, tw // 2)
                sides = [v for xs in (x - half, x + half) if 0 <= xs < res.shape[1] and (v := float(res[y, xs])) > -1.0]
                if sides and min(sides) >= score - p.coarse_line_drop:
                    res[max(0, y - th // 2):y + th // 2 + 1, max(0, x - tw):x + tw + 1] = -1.0
                    continue
            # a pyrDown level's pixel i is centred on the full-resolution pixel i / s
            out.append(Hit(score=float(score), cx=(x + 0.5 * (tw - 1)) / s, cy=(y + 0.5 * (th - 1)) / s,
                            w=tw / s, h=th / s, template=k, neutral=neutral))
            res[max(0, y - th // 2):y + th // 2 + 1, max(0, x - tw // 2):x + tw // 2 + 1] = -1.0
        return out

    def _window(self, pyramid: Pyramid, c: Hit, template_px: int, span: float | None = None) -> _Window | None:
        """The refinement window around candidate ``c`` at a resolution where its width is about
        ``template_px`` (never upsampled), taken from the nearest finer pyramid level, for
        widths up to ``span`` (``refine_scale_span`` by default) times the candidate's."""
        p = self.params
        s = min(1.0, template_px / c.w)
        src, level = pyramid.level(max(0, math.floor(math.log2(1.0 / s) + 1e-9)))
        f_level = 0.5**level  # a pyrDown level's pixel i is centred on the full-resolution pixel i / f_level
        H, W = src.shape[:2]
        span = p.refine_scale_span if span is None else span
        aspect_max = max(t.aspect for t in self._templates)
        aspect_min = min(t.aspect for t in self._templates)
        half_w = (0.5 * c.w * span + 0.3 * c.w) * f_level + 2.0
        half_h = (0.5 * c.w * span / aspect_min + 0.3 * c.w / aspect_max) * f_level + 2.0
        cx, cy = c.cx * f_level, c.cy * f_level
        x0, x1 = max(0, math.floor(cx - half_w)), min(W, math.ceil(cx + half_w) + 1)
        y0, y1 = max(0, math.floor(cy - half_h)), min(H, math.ceil(cy + half_h) + 1)
        if x1 - x0 < 4 or y1 - y0 < 4:
            return None
        win = src[y0:y1, x0:x1]
        r = s / f_level  # the remaining resize, in (0.5, 1]
        if r < 0.999:
            win = cv2.resize(win, (max(1, round(win.shape[1] * r)), max(1, round(win.shape[0] * r))),
                             interpolation=cv2.INTER_AREA)
        return _Window(self, win, x0, y0, win.shape[1] / (x1 - x0), win.shape[0] / (y1 - y0), f_level, c.w)

    def _refine(self, pyramid: Pyramid, c: Hit, screened: bool = False) -> Hit | None:
        """Best match of the templates at fine widths in a window around candidate ``c``
        (``screened``: its width is the screening's)."""
        p = self.params
        win = self._window(pyramid, c, p.refine_template_px)
        if win is None:
            return None
        match = win.match
        n = math.ceil(math.log(p.refine_scale_span) / math.log(p.refine_scale_step))
        # the own template's width ladder: from the screened width's neighbours (a full-frame
        # search) or every other step of the span (a coarse width, in a region of interest), a
        # climb to the best step, the neighbours of the best tried until neither is better, at
        # most twice the span away (the peak beyond the span)
        start = (-1, 1) if screened else range(-n + 1, n, 2)  # a coarse width: every other step of the span
        own = {j: h for j in start if (h := match(c.template, j)) is not None}
        if not own:
            return None
        while True:
            j_best = max(own, key=lambda j: own[j].score)
            fresh = [j for j in (j_best - 1, j_best + 1) if j not in own and abs(j) <= 2 * n]
            for j in fresh:
                if (h := match(c.template, j)) is not None:
                    own[j] = h
            if not fresh or max(own, key=lambda j: own[j].score) == j_best:
                break
        best = own[j_best]
        by_identity: dict[Identity, tuple[Hit, int]] = {self._templates[c.template].identity: (best, j_best)}

        def consider(k: int, steps: Sequence[int], w: _Window = win) -> None:
            for j in steps:
                h = w.match(k, j)
                prev = by_identity.get(self._templates[k].identity)
                if h is not None and (prev is None or h.score > prev[0].score):
                    by_identity[self._templates[k].identity] = (h, j)

        if best.score >= p.refine_others_score_min:
            # the other templates at the best width; their neighbouring widths only for those
            # within twice the identity margin of the best score so far (a rival that matters)
            at_best = {k: h for k in range(len(self._templates)) if k != c.template and (h := match(k, j_best))}
            top_score = max([best.score, *(h.score for h in at_best.values())])
            for k, h in at_best.items():
                prev = by_identity.get(self._templates[k].identity)
                if prev is None or h.score > prev[0].score:
                    by_identity[self._templates[k].identity] = (h, j_best)
                if h.score >= top_score - 2.0 * p.identity_margin:
                    consider(k, (j_best - 1, j_best + 1))
        ranked = sorted(by_identity.values(), key=lambda hj: -hj[0].score)
        top, j_top = ranked[0]
        if self._templates[top.template].identity is Identity.TARGET and top.score >= p.verify_score_min:
            # a target claim: every other template over twice the span (at double steps), since
            # another vessel's template fits it best at a width of its own aspect ratio
            for k, t in enumerate(self._templates):
                if t.identity is not Identity.TARGET:
                    consider(k, range(j_top - 2 * n, j_top + 2 * n + 1, 2))
            ranked = sorted(by_identity.values(), key=lambda hj: -hj[0].score)
            top, j_top = ranked[0]
        if (len(ranked) > 1 and top.score - ranked[1][0].score < p.identity_margin and top.score >= p.verify_score_min
                and c.w >= 2 * p.refine_template_px):
            # two identities about as good on a vessel seen at half its resolution or less:
            # decide at twice the resolution, where their details differ
            fine = self._window(pyramid, c, 2 * p.refine_template_px)
            if fine is not None:
                for h, j in list(ranked):
                    by_identity.pop(self._templates[h.template].identity)
                    consider(h.template, (j - 1, j, j + 1), fine)
                ranked = sorted(by_identity.values(), key=lambda hj: -hj[0].score)
                top, j_top = ranked[0]
        plain_top = top
        if p.mask_background_dn > 0.0 and p.masked_check_score_min <= top.score < p.score_full:
            # masked at the winner's width, and at its neighbours if that gains
            masked = [h for h in (match(top.template, j_top, near=top),) if h is not None]
            if masked and masked[0].score > top.score:
                masked += [h for j in (j_top - 1, j_top + 1) if (h := match(top.template, j, near=top))]
            mbest = max(masked, key=lambda h: h.score, default=None)
            if mbest is not None and mbest.score > top.score:
                top = mbest
            if self._templates[top.template].identity is Identity.TARGET and top.score >= p.verify_score_min:
                top = self._grown(pyramid, top)
        if win.box_std_dn(top) < p.min_contrast_dn:
            return None  # a flat patch (sky, the codec's blocks on it): NCC finds patterns in anything
        return self._with_margin(pyramid, win, top, plain_top, ranked)

    def _with_margin(self, pyramid: Pyramid, win: _Window, top: Hit, plain_top: Hit,
                     ranked: Sequence[tuple[Hit, int]]) -> Hit:
        """``top`` with its margin over the best other identity at this vessel.  A rival's best
        match elsewhere in the window (another vessel) is taken again near the hit; when the hit
        was rescored masked or at a grown width, so are the rivals, so that the margin compares
        like with like."""
        p = self.params
        if self._unscaled_confidence(top) < p.margin_rescore_confidence_min:
            # a hit that cannot be confirmed whatever its margin: the margin from the scores the
            # refinement has (no rescoring of the rivals, the costly part of a refinement)
            near = [h.score for h, _ in ranked if box_overlap(h, top) > 0.0
                    and self._templates[h.template].identity is not self._templates[top.template].identity]
            return Hit(top.score, top.cx, top.cy, top.w, top.h, top.template,
                       top.score - max(near) if near else 1.0)
        grown = top.w > 1.1 * plain_top.w
        # only a hit that can become confident is worth the rivals' rescoring
        rescored = top is not plain_top and top.score >= p.verify_score_min
        if rescored and self._templates[top.template].identity is Identity.TARGET:
            return self._part_of_rival(pyramid, self._target_margin(pyramid, top))
        ref = self._window(pyramid, top, p.refine_template_px) if grown else win
        rivals: list[float] = []
        for h, j in ranked:
            if self._templates[h.template].identity is self._templates[top.template].identity:
                continue
            steps = (-2, 0, 2) if grown else (j - 1, j, j + 1)
            scores = [h.score] if box_overlap(h, top) >= 0.5 and not grown else []
            if ref is not None and (not scores or rescored):
                for jj in steps:
                    for masked in (False, True) if rescored else (False,):
                        g = ref.match(h.template, jj, near=top, masked=masked)
                        if g is not None:
                            scores.append(g.score)
            if not scores and box_overlap(h, top) > 0.0:
                scores = [h.score]
            if scores:
                rivals.append(max(scores))
        margin = top.score - max(rivals) if rivals else 1.0
        hit = Hit(top.score, top.cx, top.cy, top.w, top.h, top.template, margin)
        return self._part_of_rival(pyramid, hit) if self._templates[top.template].identity is Identity.TARGET else hit

    def _part_of_rival(self, pyramid: Pyramid, hit: Hit) -> Hit:
        """A confirmable target hit may be a part of a larger other vessel (its bow, its
        superstructure): every other template at ``grow_factors`` times the hit's width (and two
        ladder steps either side), wherever its box holds the hit (60 % of it), plain and at the
        middle width also masked; the margin becomes at most the hit's score less the best.  A
        hit whose margin is already ``part_check_margin_max`` or more is not examined."""
        p = self.params
        if hit.margin >= p.part_check_margin_max:
            return hit  # the other templates fit nothing about as well here: not examined
        best_rival = -1.0
        for factor in p.grow_factors:
            big = Hit(hit.score, hit.cx, hit.cy, hit.w * factor, hit.h * factor, hit.template)
            win = self._window(pyramid, big, p.refine_template_px)
            if win is None:
                continue
            for k, t in enumerate(self._templates):
                if t.identity is Identity.TARGET:
                    continue
                for j in (-2, 0, 2):
                    g = win.match(k, j, masked=False)
                    if g is None or box_overlap(hit, g) < 0.6:
                        continue
                    best_rival = max(best_rival, g.score)
                    if j == 0:
                        # and masked where it is, as the hit may have been (like with like)
                        m = win.match(k, j, near=g)
                        if m is not None and box_overlap(hit, m) >= 0.6:
                            best_rival = max(best_rival, m.score)
        if best_rival <= -1.0 or hit.score - best_rival >= hit.margin:
            return hit
        return Hit(hit.score, hit.cx, hit.cy, hit.w, hit.h, hit.template, hit.score - best_rival)

    def _target_margin(self, pyramid: Pyramid, top: Hit) -> Hit:
        """A target hit rescored masked or at a grown width against every other template, plain
        and masked, over twice the refinement span around its width, near it: the tools that
        lift a target on the horizon must lift another vessel there as well."""
        p = self.params
        ref = self._window(pyramid, top, p.refine_template_px)
        n = math.ceil(math.log(p.refine_scale_span) / math.log(p.refine_scale_step))
        best_rival = -1.0
        for k, t in enumerate(self._templates):
            if t.identity is Identity.TARGET or ref is None:
                continue
            for j in range(-2 * n, 2 * n + 1, 2):
                for masked in (False, True):
                    g = ref.match(k, j, near=top, masked=masked)
                    if g is not None and box_overlap(g, top) >= 0.5:
                        best_rival = max(best_rival, g.score)
        margin = top.score - best_rival if best_rival > -1.0 else 1.0
        return Hit(top.score, top.cx, top.cy, top.w, top.h, top.template, margin)

    def _grown(self, pyramid: Pyramid, hit: Hit) -> Hit:
        """An imperfect target hit may be a part of the target (its hull on the horizon, the
        superstructure against the sky): the target's template, masked, at ``grow_factors``
        times its width around it; the better of those and the hit."""
        p = self.params
        best = hit
        for factor in p.grow_factors:
            big = Hit(hit.score, hit.cx, hit.cy, hit.w * factor, hit.h * factor, hit.template)
            win = self._window(pyramid, big, p.refine_template_px)
            if win is None:
                continue
            for j in (-2, 0, 2):
                h = win.match(hit.template, j)
                if h is None:
                    continue
                m = win.match(hit.template, j, near=h)
                h = m if m is not None and m.score > h.score else h
                if h.score > best.score + p.grow_score_gain:
                    best = Hit(h.score, h.cx, h.cy, h.w, h.h, h.template, hit.margin)
        return best


class _Window:
    """A refinement window: ``win`` (8-bit) cut from a pyramid level at ``(x0, y0)`` and resized
    by ``(sx, sy)``; level pixels are full-resolution pixels times ``f_level``."""

    def __init__(self, det: TemplateDetector, win: ImageU8, x0: int, y0: int, sx: float, sy: float, f_level: float,
                 width_px: float) -> None:
        self.det, self.win, self.x0, self.y0, self.sx, self.sy, self.f_level = det, win, x0, y0, sx, sy, f_level
        self.tw_c = width_px * f_level * sx  # the candidate's width in window pixels

    def to_full(self, xw: float, yw: float) -> tuple[float, float]:
        """Window pixel -> level pixel (the resize maps pixel areas) -> full-resolution pixel."""
        return ((self.x0 + (xw + 0.5) / self.sx - 0.5) / self.f_level,
                (self.y0 + (yw + 0.5) / self.sy - 0.5) / self.f_level)

    def box_std_dn(self, hit: Hit) -> float:
        """Standard deviation of the window's grey levels under ``hit``'s box (digital numbers)."""
        f, sx, sy = self.f_level, self.sx, self.sy
        x0 = max(0, round(((hit.cx - 0.5 * hit.w) * f - self.x0) * sx))
        y0 = max(0, round(((hit.cy - 0.5 * hit.h) * f - self.y0) * sy))
        x1 = min(self.win.shape[1], round(((hit.cx + 0.5 * hit.w) * f - self.x0) * sx))
        y1 = min(self.win.shape[0], round(((hit.cy + 0.5 * hit.h) * f - self.y0) * sy))
        if x1 - x0 < 2 or y1 - y0 < 2:
            return 0.0
        return float(np.std(self.win[y0:y1, x0:x1]))

    def match(self, k: int, j: int, near: Hit | None = None, masked: bool = True,
              neutral: bool = False) -> Hit | None:
        """Template ``k`` at refinement ladder step ``j`` (width ``tw_c * refine_scale_step**j``)
        over the window; ``near``: only where the box stays within a fifth of its size of that
        hit's box, and with the template's background masked (``masked``); ``neutral``: its
        neutral-background version."""
        step = self.det.params.refine_scale_step
        win, sx, sy, f = self.win, self.sx, self.sy, self.f_level
        tw = max(4, round(self.tw_c * step**j))
        tpl, mask = self.det._scaled(k, tw, neutral=neutral)
        th = tpl.shape[0]
        if not masked:
            mask = None
        if tw >= win.shape[1] or th >= win.shape[0] or (near is not None and masked and mask is None):
            return None
        ox = oy = 0
        if near is not None:
            # the near hit's top-left corner in window pixels (to_full inverted), +- a margin
            xl = (near.cx * f - self.x0 + 0.5) * sx - 0.5 - 0.5 * (tw - 1)
            yl = (near.cy * f - self.y0 + 0.5) * sy - 0.5 - 0.5 * (th - 1)
            mx, my = max(2, round(0.2 * tw)), max(2, round(0.2 * th))
            ox, oy = max(0, round(xl) - mx), max(0, round(yl) - my)
            sub = win[oy:min(win.shape[0], round(yl) + th + my), ox:min(win.shape[1], round(xl) + tw + mx)]
            if sub.shape[1] <= tw or sub.shape[0] <= th:
                return None
            if mask is None:
                res = cv2.matchTemplate(sub, tpl, cv2.TM_CCOEFF_NORMED)
            else:
                res = np.nan_to_num(cv2.matchTemplate(sub, tpl, cv2.TM_CCOEFF_NORMED, mask=mask),
                                    nan=-1.0, posinf=-1.0, neginf=-1.0)
                np.clip(res, -1.0, 1.0, out=res)
        else:
            res = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED)
        _, score, _, (bx, by) = cv2.minMaxLoc(res)
        dx, dy = subpixel(res, bx, by)
        ux, uy = self.to_full(ox + bx + dx + 0.5 * tw - 0.5, oy + by + dy + 0.5 * th - 0.5)
        return Hit(score=float(score), cx=ux, cy=uy, w=tw / (sx * f), h=th / (sy * f), template=k)
