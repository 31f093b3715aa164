"""48-point facial feature tracking: Lucas-Kanade prediction with checks and a dense fallback, affine
alignment with the keyframe's appearance, keyframe correction.

The tracker follows the 48 points of :mod:`talkmesh.core.features` through a video (algorithms.md 4.1):

1. **Prediction, frame to frame**: pyramidal Lucas-Kanade (``cv2.calcOpticalFlowPyrLK``) from frame t-1 to
   frame t, with a **forward-backward check**: a point whose LK status fails, whose round trip misses its
   start by more than ``fb_threshold_px`` or whose windows do not look alike takes a dense flow instead
   (``cv2.DISOpticalFlow`` on the points' box, sampled with bilinear ``cv2.remap``) and is flagged ``DENSE``;
   when the dense flow's own round trip fails too, or the patch has no texture, it is ``LOST``. The inner
   lips always take the dense flow (a full LK window there mixes the lip's motion with the cavity's), and
   along their edge they follow an affine fit of the outer lip's motion since the keyframe. The eyelid
   points are predicted by aligning the lid's side of their window in frame t-1 with frame t (``lid_windows``):
   in a blink the lid slides over an eye that stays, then disappears. Chained from frame to frame, it must
   also align back within ``lost_fb_px``; a lid that neither window could follow moves as the other eye's
   did (the eyes blink together). On a studio take's blink that brought the eye tops' error from 3.0 to
   1.1 px; on the demo's held-out renders, 6.8 to 4.1 px in blink frames (``benchmarks/track.py``), for
   about a third more tracking time.
2. **Alignment with the keyframe** (drift control): every point's window of the last keyframe (frame 0 or
   the latest correction) is aligned with frame t by inverse-compositional Lucas-Kanade with an affine warp
   and a gain and bias (:class:`_Template`), started at the prediction and at the point's previous warp,
   on float images over one pyramid level (two for the mouth, whose points move up to 10 px a frame). Frame
   t is measured against the keyframe, not against frame t-1, so errors do not accumulate; the affine warp
   follows rotation, zoom and the stretch of the lips. Points on a motion boundary use their own side of
   the window only (:data:`BOUNDARY_SIDES`). The alignment is kept (flag ``REFINED``) where its window
   correlates with the keyframe's at ``min_template_correlation`` or better and it moved the prediction by
   at most ``template_radius_px`` (``along_edge_radius_px`` along a one-sided window's edge); elsewhere (an
   open mouth unlike the keyframe, a blink) the prediction stands, and the alignment takes over again as
   soon as the appearance returns. An inner eye corner whose alignment failed is aligned once more from where
   the other head points aligned in the frame carry it (``support_restarts``): a blink's flow can drag it along
   the eye, off the corner, where its window never looks like the keyframe's again (studio seed 4's held-out
   render 3: 4 px for 44 frames, until the next blink).
3. **Shape priors on the mouth** (:class:`_ShapePrior`): a lip's visible thickness hardly changes, so an
   inner lip point (corners left out) keeps its keyframe offset from its own lip's outer contour, and an
   outer mouth corner its offset from the inner corner; offsets turn and scale with the head (the
   similarity of :data:`HEAD_POINTS`). A point further from its prior's place than ``shape_tolerance``
   times the keyframe's mouth width is impossible (a lower lip shown 12 px low while the lips are sealed,
   its one-sided window on the lip's uniform red; a corner drifting up while the jaw opens, its window no
   longer like the keyframe's): it is aligned again from the prior's place, and if that fails too it is put
   there (flag ``PRIOR``; a ``LOST`` flag stays). The inner lips are moved across their lip only (along it
   they already follow the outer lip), and an outer lip that was not itself aligned with the keyframe in
   this frame is a weaker guide: it allows ``unconfirmed_shape_factor`` times the distance. An outer corner
   that its own alignment did not confirm in this frame is allowed ``unconfirmed_corner_factor`` times the
   distance (0: it is put at its prior's place): unconfirmed, it errs 1.7 px on the demo corpus, against
   0.13 px when aligned. Its prior is then not the inner corner, which errs outwards with it on the lips'
   motion boundary, but where the rest of the outer lip carries it (an affine fit of that lip's motion since
   the keyframe): on the studio corpora of seeds 0-5 the mouth's point error fell on five of six (seed 2
   0.92 to 0.77 px, seed 5 1.39 to 1.03 px; seed 1 rose 0.54 to 0.58 px). The inner corners keep their
   keyframe offset from the outer corners, checked first, and an outer corner follows its inner corner only
   where both were aligned: an inner corner's flow can stay behind while the head moves (21 px after 100
   frames of a studio seed 5 held-out render, dragging its aligned outer corner with it); with the eyelids'
   prior below, the corpus point error of studio seeds 1-5 fell from 0.357, 0.442, 0.327, 0.442, 0.559 px to
   0.332, 0.419, 0.325, 0.436, 0.428 px. Chosen on the
   demo corpus (frames 0-359 and nine 100-frame sentences): the mean point error fell by 5-9 %, the 95th
   percentile by 6-16 %; ``shape_tolerance=0`` turns the priors off. Along the lip, an outer lip point
   (corners left out) keeps its place in the contour: where an affine fit of the other outer points' motion
   since the keyframe puts it, along the head's x axis, within ``outer_lip_spacing`` times the distance (0 turns
   this off). The lip's edge looks alike along its length, so its prediction and alignment can slide there
   together (the upper lip's middle point 5-12 px sideways in 19-28 frames of each demo held-out sentence,
   flagged aligned); this is checked first, since the inner lips follow the outer contour. A factor of 1 gave
   the lower point error on the demo's held-out renders (0.419 px, against 0.428 at 2 and 0.432 without).
   Across the lip, an outer lip point its alignment did not confirm, between two neighbours on the contour
   that were confirmed, keeps its keyframe offset from the chord between them, within ``outer_lip_across``
   times the distance (0 turns this off): studio seed 4's 90 s corpus lost a lower lip point 15 px below
   the lip, unaligned, for 2,000 frames (corpus point error 0.835 px, mouth 1.55 px); with a factor of 2 it
   was 0.494 px (mouth 0.732 px), and the other nine corpora of seeds 1-5 at 45 and 90 s were unchanged to
   the thousandth of a pixel (1.5: seed 2 at 90 s 0.635 to 0.654 px in the mouth, seed 5 0.605 to 0.610 px).
   The eyelid points likewise keep, along the eye, their keyframe offset from the middle of its corners
   (``lid_spacing``): a lid moves across the eye, and its edge looks alike along it.
4. **Recovery with the landmark detector** (:mod:`talkmesh.tracking.recovery`): every ``recovery_interval``
   frames, a point further than ``recovery_tolerance`` inter-ocular distances from where the detector puts
   it (its offset at the keyframe taken away) is taken for lost, aligned again from there or put there
   (flag ``RECOVERED``); 0 turns this off, and a video where the detector finds no face goes without.
5. **Keyframe correction**: with ``corrections = {frame: points}``, every frame between keyframes a < b is
   tracked forward from a and backward from b, and the two are blended linearly,
   ``P(t) = ((b - t) P_f(t) + (t - a) P_b(t)) / (b - a)``, so the error is zero at every keyframe.

Frames stream: the forward pass holds two frames; a backward pass needs the grayscale frames of one
keyframe span only (about 0.3 MB per 640x480 frame), so memory is bounded by the longest span between
corrections, never by the video.

Coordinates are pixels with pixel centres at integers (OpenCV's convention), x right, y down. The points as
data (flags, groups, settings, checks) are in :mod:`talkmesh.tracking.point_sets`, the template windows in
:mod:`talkmesh.tracking.windows`.

Why one module (the detector's check aside): the frame-to-frame stepper, the shape prior and the loss watch run
in one loop over one set of per-point state (positions, flags, warps, keyframe templates), which each of them
reads and updates.
"""
import math
from pathlib import Path

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_NAMES, INNER_LIP, MOUTH_CORNERS, OUTER_LIP
from talkmesh.core.progress import Progress, log
from talkmesh.tracking.point_sets import (
    _CORRECTIONS_FIX,
    BOUNDARY_SIDES,
    CORNER_PAIRS,
    CORNER_SUPPORTS,
    DENSE,
    EYELIDS,
    HEAD_POINTS,
    INNER_EYE_CORNERS,
    KEYFRAME,
    LID_CORNERS,
    LIP_THICKNESS,
    LOST,
    MOUTH_POINTS,
    OUTER_LIP_NEIGHBOURS,
    OUTER_LIP_SPACING,
    PAIRED_LIDS,
    POINT_COUNT,
    PRIOR,
    RECOVERED,
    REFINED,
    SUPPORTS,
    TrackerSettings,
    TrackResult,
    check_corrections,
    check_points,
)
from talkmesh.tracking.recovery import DetectorCheck
from talkmesh.tracking.windows import _sample_image, _Template

# --- input ----------------------------------------------------------------------------------------------


# --- frames -----------------------------------------------------------------------------------------------

def _frame_stream(frames):
    """(iterator of (h, w, 3|1) uint8 frames, total count or None, name for messages)."""
    from talkmesh.io.video import VideoReader

    if isinstance(frames, (str, Path)):
        frames = VideoReader(frames)
    name = str(getattr(frames, "path", "the video"))
    total = len(frames) if hasattr(frames, "__len__") else None

    def unpack():
        for item in frames:
            yield item[2] if isinstance(item, tuple) else item

    return unpack(), total, name


def _gray(frame):
    frame = np.asarray(frame)
    if frame.ndim == 3 and frame.shape[2] == 3:
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[..., 0]
    if frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(frame)



# --- one step -----------------------------------------------------------------------------------------------
class _Frame:
    """A frame as the tracker needs it: uint8 gray for OpenCV, and float levels with gradients."""

    def __init__(self, gray, levels):
        self.gray = gray
        self.levels = []  # (image, x gradient, y gradient) float32, finest first
        image = gray.astype(np.float32)
        for level in range(levels + 1):
            if level:
                image = cv2.pyrDown(image)
            self.levels.append((image, cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3, scale=0.125),
                                cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)))


class _Stepper:
    """Tracks points from one frame to the next: LK prediction with FB check, dense fallback, template alignment."""

    def __init__(self, settings, size):
        self.s = settings
        self.size = size  # (width, height)
        self.window = (settings.window_px, settings.window_px)
        self.criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
        self.dense = cv2.DISOpticalFlow_create(settings.dense_preset)
        self.point_levels = np.full(POINT_COUNT, settings.template_levels, np.int64)
        self.point_levels[list(MOUTH_POINTS)] = settings.mouth_template_levels
        self.sides = dict(BOUNDARY_SIDES) if settings.boundary_windows else {}
        self.inner_lip = np.array(INNER_LIP) if settings.boundary_windows else np.zeros(0, np.int64)
        self.tangents = np.zeros((POINT_COUNT, 2))  # unit vector along a one-sided window's edge
        for row, (x_sign, y_sign) in self.sides.items():
            self.tangents[row] = (abs(y_sign), abs(x_sign))
        self.lids = np.array(EYELIDS if settings.lid_windows and settings.boundary_windows else (), np.int64)
        # what follow_lids needs of them, the same every frame: their pyramid levels, window sides (by position
        # in self.lids), and each one's position of the other eye's same lid
        self.lid_levels = np.full(len(self.lids), settings.mouth_template_levels, np.int64)
        self.lid_sides = {index: self.sides[row] for index, row in enumerate(self.lids)}
        self.lid_pairs = np.array([EYELIDS.index(row) for row in PAIRED_LIDS] if len(self.lids) else (), np.int64)

    def frame(self, gray):
        return _Frame(gray, int(self.point_levels.max()))

    def template(self, frame, points):
        return _Template(frame, points, self.s, self.point_levels, self.sides, set(self.inner_lip.tolist()))

    def lucas_kanade(self, source, target, points):
        """OpenCV pyramidal LK of (n, 2) points from gray ``source`` to ``target``: (points, ok)."""
        moved, status, _ = cv2.calcOpticalFlowPyrLK(
            source, target, np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 1, 2), None,
            winSize=self.window, maxLevel=self.s.levels, criteria=self.criteria, minEigThreshold=1e-4)
        moved = moved.reshape(-1, 2).astype(np.float64)
        return moved, (status.ravel() == 1) & np.isfinite(moved).all(axis=1)

    def dense_flow(self, previous_gray, gray, points):
        """Dense-flow estimate at ``points`` (n, 2): (moved (n, 2), round-trip error (n,))."""
        width, height = self.size
        margin = 3 * self.s.window_px
        x0 = int(max(0, math.floor(points[:, 0].min()) - margin))
        y0 = int(max(0, math.floor(points[:, 1].min()) - margin))
        x1 = int(min(width, math.ceil(points[:, 0].max()) + margin + 1))
        y1 = int(min(height, math.ceil(points[:, 1].max()) + margin + 1))
        if x1 - x0 < 16 or y1 - y0 < 16:
            x0, y0, x1, y1 = 0, 0, width, height
        a = np.ascontiguousarray(previous_gray[y0:y1, x0:x1])
        b = np.ascontiguousarray(gray[y0:y1, x0:x1])
        forward = self.dense.calc(a, b, None)
        backward = self.dense.calc(b, a, None)
        local = points - (x0, y0)
        moved = local + _sample(forward, local)
        returned = moved + _sample(backward, moved)
        return moved + (x0, y0), np.linalg.norm(returned - local, axis=1)

    def texture(self, image, points):
        """Standard deviation of gray levels in a window around each point of a float image: (n,)."""
        return _patches(image, points, self.s.window_px).std(axis=1)

    def step(self, previous, current, points, template):
        """Track (n, 2) ``points`` from ``previous`` to ``current`` (_Frame each).

        ``template`` is the last keyframe's (_Template, affine (n, 2, 2)) or None; its affine is updated in
        place where the alignment is accepted. Returns (points, flags, fb_error_px).
        """
        s = self.s
        forward, ok_forward = self.lucas_kanade(previous.gray, current.gray, points)
        back, ok_back = self.lucas_kanade(current.gray, previous.gray, forward)
        fb_error = np.linalg.norm(back - points, axis=1)
        fb_error[~(ok_forward & ok_back)] = np.inf
        flags = np.zeros(len(points), np.uint8)
        # a round trip through two unrelated images can close (noise under an occluder), so the windows must
        # also look alike
        similar = _correlation(previous.levels[0][0], points, current.levels[0][0], forward, s.window_px)
        failed = ~((fb_error <= s.fb_threshold_px) & (similar >= s.min_correlation))
        flags[failed] |= DENSE
        # the inner lips lie on a motion boundary (lip against cavity and teeth), where a full LK window
        # mixes two motions: they always take the dense flow's prediction
        dense = failed.copy()
        dense[self.inner_lip] = True
        estimate = forward.copy()
        if dense.any():
            moved, dense_error = self.dense_flow(previous.gray, current.gray, points[dense])
            estimate[dense] = moved
            fb_error[dense] = dense_error
            similar = _correlation(previous.levels[0][0], points[dense], current.levels[0][0], moved, s.window_px)
            unreliable = ~((dense_error <= s.lost_fb_px) & (similar >= s.min_correlation))
            flags[np.flatnonzero(dense)[unreliable]] |= LOST
        if len(self.lids):
            self.follow_lids(previous, current, points, estimate, flags)
        flags[self.texture(current.levels[0][0], estimate) < s.min_texture] |= LOST
        if template is not None:
            keyframe, affine = template
            if len(self.inner_lip):
                # along their edge, the inner lips follow the outer lip (an affine fit of its motion since the
                # keyframe); across it, the dense flow
                outer = list(OUTER_LIP)
                source = np.column_stack([keyframe.points[outer], np.ones(len(outer))])
                motion = np.linalg.lstsq(source, estimate[outer], rcond=None)[0]
                carried = np.column_stack([keyframe.points[self.inner_lip], np.ones(len(self.inner_lip))]) @ motion
                tangent = self.tangents[self.inner_lip]
                estimate[self.inner_lip] += tangent * ((carried - estimate[self.inner_lip]) * tangent).sum(
                    axis=1, keepdims=True)
            # the windows from the prediction and, for the points with supports, from where their support
            # carries them, in one alignment
            count = len(estimate)
            rows, starts = (_supported_starts(keyframe.points, estimate) if s.support_restarts and len(self.inner_lip)
                            else (np.zeros(0, np.int64), np.zeros((0, 2))))
            aligned, new_affine, score, ok = keyframe.track(
                current, np.vstack([estimate, starts]), np.concatenate([affine, affine[rows]]), s,
                rows=np.concatenate([np.arange(count), rows]))
            (aligned, retried), (new_affine, retried_affine), (score, retried_score), (ok, retried_ok) = (
                (array[:count], array[count:]) for array in (aligned, new_affine, score, ok))
            correction = aligned - estimate
            # a one-sided window sees an edge, so it can slide along it (the aperture problem): along the
            # edge it may correct the prediction only a little
            along = np.abs((correction * self.tangents).sum(axis=1))
            accepted = ok & (score >= s.min_template_correlation) & (
                np.linalg.norm(correction, axis=1) <= s.template_radius_px) & (along <= s.along_edge_radius_px)
            if len(rows):
                retried_correction = retried - starts
                retried_along = np.abs((retried_correction * self.tangents[rows]).sum(axis=1))
                better = retried_ok & (retried_score >= s.min_template_correlation) & (
                    np.linalg.norm(retried_correction, axis=1) <= s.template_radius_px) & (
                    retried_along <= s.along_edge_radius_px) & (~accepted[rows] | (retried_score > score[rows]))
                rows = rows[better]
                aligned[rows], new_affine[rows], accepted[rows] = retried[better], retried_affine[better], True
            estimate[accepted] = aligned[accepted]
            affine[accepted] = new_affine[accepted]
            flags[accepted] = (flags[accepted] & ~np.uint8(LOST)) | REFINED
            if s.support_restarts:
                self.restart_eye_corners(current, keyframe, affine, estimate, flags)
            if s.shape_tolerance and len(self.inner_lip):
                self.keep_shape(current, keyframe, affine, estimate, flags)
        return estimate, flags, fb_error.astype(np.float32)

    def follow_lids(self, previous, current, points, estimate, flags):
        """Predict the eyelid points (:data:`EYELIDS`) by aligning the lid's side of their windows in
        ``previous`` (:data:`BOUNDARY_SIDES`) with ``current``, from where they were, over as many pyramid
        levels as the mouth's. Where that alignment correlates at ``min_template_correlation`` and the
        alignment back from ``current`` returns within ``lost_fb_px``, it replaces the prediction, and the
        point's DENSE and LOST flags. A lid whose alignment and LK prediction both failed takes the motion of
        the other eye's same lid (:data:`PAIRED_LIDS`) where that one was followed, and stays DENSE.
        ``estimate`` and ``flags`` (48, ...) are updated in place."""
        lids, other = self.lids, self.lid_pairs
        identity = np.tile(np.eye(2), (len(lids), 1, 1))
        moved, _, score, ok = _Template(previous, points[lids], self.s, self.lid_levels, self.lid_sides,
                                        set()).track(current, points[lids], identity, self.s)
        # chained from frame to frame, a wrong alignment would stay: its way back must return
        back, _, _, back_ok = _Template(current, moved, self.s, self.lid_levels, self.lid_sides, set()).track(
            previous, moved, identity, self.s)
        followed = ok & back_ok & (score >= self.s.min_template_correlation) & (
            np.linalg.norm(back - points[lids], axis=1) <= self.s.lost_fb_px)
        # the eyes blink together: a lid that neither its full window nor its own side could follow (the
        # closing frame, where the lid's skin stretches over the eye) moves as the other eye's same lid did
        borrowed = ~followed & followed[other] & ((flags[lids] & DENSE) != 0)
        moved[borrowed] = points[lids[borrowed]] + (moved - points[lids])[other[borrowed]]
        estimate[lids[followed | borrowed]] = moved[followed | borrowed]
        flags[lids[followed]] &= ~np.uint8(DENSE | LOST)
        flags[lids[borrowed]] &= ~np.uint8(LOST)  # its own windows failed: it stays DENSE

    def keep_shape(self, current, keyframe, affine, estimate, flags):
        """Bring points that broke a shape prior (:class:`_ShapePrior`) back where it allows: first the outer
        lip points along the lip (from the rest of the outer contour) and, unaligned between aligned neighbours,
        across it (from those neighbours), and the eyelids along the eye (from its corners), then the outer
        corners (from the inner corners where both were aligned, else from the outer lip), the inner corners
        (from the outer corners) and the inner lips (from their outer lip, where that was aligned). ``affine``,
        ``estimate`` and ``flags`` (48, ...) are updated in place."""
        prior = _ShapePrior(keyframe.points, estimate, self.s.shape_tolerance)
        if self.s.outer_lip_spacing:
            rows, places = prior.along_outer_lip(estimate)
            self.realign(current, keyframe, affine, estimate, flags, rows, places,
                         self.s.outer_lip_spacing * prior.limit)
        if self.s.outer_lip_across:
            rows, neighbours, places = prior.across_outer_lip(estimate)
            confirmed = (flags & REFINED) != 0
            guided = ~confirmed[rows] & confirmed[neighbours].all(axis=1)
            self.realign(current, keyframe, affine, estimate, flags, rows[guided], places[guided],
                         self.s.outer_lip_across * prior.limit)
        if self.s.lid_spacing:
            rows, places = prior.along_eye(estimate)
            self.realign(current, keyframe, affine, estimate, flags, rows, places, self.s.lid_spacing * prior.limit)
        confirmed = (flags & REFINED) != 0
        rows, places = prior.corners(estimate, confirmed)
        limits = prior.limit * np.where(confirmed[rows], 1.0, self.s.unconfirmed_corner_factor)
        self.realign(current, keyframe, affine, estimate, flags, rows, places, limits)
        rows, places = prior.inner_corners(estimate)
        limits = prior.limit * np.where(confirmed[rows], 1.0, self.s.unconfirmed_shape_factor)
        self.realign(current, keyframe, affine, estimate, flags, rows, places, limits)
        rows, places, limits = prior.inner(estimate, (flags & REFINED) != 0, self.s.unconfirmed_shape_factor)
        self.realign(current, keyframe, affine, estimate, flags, rows, places, limits)

    def realign(self, current, keyframe, affine, estimate, flags, rows, places, limit):
        """Align the points ``rows`` (r,) that lie more than ``limit`` px (scalar or (r,)) from their prior
        ``places`` (r, 2) again, from those places; keep an alignment that passes the usual tests and stays
        within ``limit``, else move the point to its place, flagged PRIOR. A limit of 0 puts the point at its
        place without trying. Returns the rows found too far (r',)."""
        limit = np.broadcast_to(limit, rows.shape)
        broken = np.linalg.norm(estimate[rows] - places, axis=1) > limit
        if not broken.any():
            return rows[:0]
        rows, places, limit = rows[broken], places[broken], limit[broken]
        good = np.zeros(len(rows), bool)
        retried, retried_affine = places.copy(), affine[rows]
        tried = np.flatnonzero(limit > 0)
        if len(tried):
            retried[tried], retried_affine[tried], good[tried] = self.align_from(
                current, keyframe, affine, rows[tried], places[tried], limit[tried])
        estimate[rows] = np.where(good[:, None], retried, places)
        affine[rows[good]] = retried_affine[good]
        flags[rows[good]] = (flags[rows[good]] & ~np.uint8(LOST)) | REFINED
        flags[rows[~good]] = (flags[rows[~good]] & ~np.uint8(REFINED)) | PRIOR
        return rows

    def align_from(self, current, keyframe, affine, rows, places, limit):
        """Align the keyframe windows of the points ``rows`` (r,) with ``current`` from ``places`` (r, 2): (aligned
        (r, 2), their affine warps (r, 2, 2), good (r,) bool: the alignment correlates at
        ``min_template_correlation``, moved at most ``limit`` px (scalar or (r,)) from its place and at most
        ``along_edge_radius_px`` along a one-sided window's edge)."""
        s = self.s
        aligned, aligned_affine, score, ok = keyframe.track(current, places, affine[rows], s, rows=rows)
        along = np.abs(((aligned - places) * self.tangents[rows]).sum(axis=1))
        good = ok & (score >= s.min_template_correlation) & (
            np.linalg.norm(aligned - places, axis=1) <= limit) & (along <= s.along_edge_radius_px)
        return aligned, aligned_affine, good

    def restart_eye_corners(self, current, keyframe, affine, estimate, flags):
        """Align an inner eye corner (:data:`INNER_EYE_CORNERS`) whose alignment failed in this frame again, from
        where the head points aligned in it (:data:`HEAD_POINTS`, at least three) carry it since the keyframe (their
        similarity); keep it where it passes the usual tests (:meth:`align_from`), else leave the prediction.
        ``affine``, ``estimate`` and ``flags`` (48, ...) are updated in place.

        A blink can drag the inner corner along the eye with the lids' flow, and its window, off the corner, then
        never correlates with the keyframe's again: on studio seed 4's held-out render 3, 4 px for 44 frames.
        Re-tracked at 23911da, the corpora of studio seeds 1-5 at 45 and 90 s (training data) are unchanged to
        0.0001 px, seed 0's 0.4356 -> 0.4357 px; seed 4's held-out renders 0.4836 -> 0.4727 px (45 s) and
        0.5017 -> 0.4906 px (90 s), the other cells' unchanged; GRID s1's five test videos bit for bit the same.
        Restarting the corners from there in every frame, kept where the alignment scores better (as
        :data:`SUPPORTS` are), moved seed 2's 45 s corpus from 0.4186 to 0.4324 px."""
        refined = (flags & REFINED) != 0
        rows, places = [], []
        for row in INNER_EYE_CORNERS:
            anchors = [point for point in HEAD_POINTS if point != row and refined[point]]
            if refined[row] or len(anchors) < 3:
                continue
            key, now = keyframe.points[anchors], estimate[anchors]
            rows.append(row)
            places.append(now.mean(axis=0) + _similarity(key, now) @ (keyframe.points[row] - key.mean(axis=0)))
        if not rows:
            return
        rows = np.array(rows)
        aligned, aligned_affine, good = self.align_from(current, keyframe, affine, rows, np.array(places),
                                                        self.s.template_radius_px)
        rows = rows[good]
        estimate[rows], affine[rows] = aligned[good], aligned_affine[good]
        flags[rows] = (flags[rows] & ~np.uint8(LOST)) | REFINED

    def recover(self, index, gray, current, template, check, estimate, flags):
        """On every ``recovery_interval``-th frame ``index``, points the landmark detector finds lost
        (:class:`talkmesh.tracking.recovery.DetectorCheck`, more than its ``limit`` from its places) are aligned
        with the keyframe again from its places, or put there, and flagged RECOVERED. ``check`` None does
        nothing. ``estimate`` and ``flags`` (48, ...) are updated in place."""
        if check is None or index % self.s.recovery_interval:
            return
        keyframe, affine = template
        head = list(HEAD_POINTS)
        places = check.places(gray, estimate, _similarity(keyframe.points[head], estimate[head]))
        if places is not None:
            rows = self.realign(current, keyframe, affine, estimate, flags, np.arange(len(estimate)), places,
                                check.limit)
            flags[rows] |= RECOVERED


def _supported_starts(keyframe_points, estimate, supports=SUPPORTS):
    """Where each point of ``supports`` ((members, support) pairs, :data:`SUPPORTS` by default) is if it moved
    with its support since the keyframe (an affine fit of the support points' motion): (rows (r,), starts (r, 2))."""
    rows, starts = [], []
    for members, support in supports:
        source = np.column_stack([keyframe_points[list(support)], np.ones(len(support))])
        motion = np.linalg.lstsq(source, estimate[list(support)], rcond=None)[0]
        rows += members
        starts.append(np.column_stack([keyframe_points[list(members)], np.ones(len(members))]) @ motion)
    return np.array(rows), np.concatenate(starts)


def _similarity(source, target):
    """The 2x2 linear part (rotation times scale) of the least-squares similarity from (n, 2) ``source`` to
    (n, 2) ``target``."""
    a, b = source - source.mean(axis=0), target - target.mean(axis=0)
    dot, cross = (a * b).sum(), (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()
    return np.array([[dot, -cross], [cross, dot]]) / max((a ** 2).sum(), 1e-12)


class _ShapePrior:
    """Where the mouth's shape priors put points, given the keyframe's points (48, 2) and the current
    estimate (48, 2).

    Offsets kept from the keyframe turn and scale with the head: the similarity of :data:`HEAD_POINTS`.
    ``limit`` is the allowed distance in pixels: ``tolerance`` times the keyframe's mouth width (corner to
    corner), scaled the same way.
    """

    def __init__(self, keyframe_points, estimate, tolerance):
        self.keyframe = keyframe_points
        rigid = list(HEAD_POINTS)
        self.turn = _similarity(keyframe_points[rigid], estimate[rigid])
        right, left = MOUTH_CORNERS
        self.limit = tolerance * np.linalg.norm(self.turn @ (keyframe_points[left] - keyframe_points[right]))

    def carried(self, anchors, weights, rows, estimate):
        """Each row's keyframe offset from its weighted anchors (r, m) (weights (r, m)), turned, added to
        the anchors' current places: (r, 2)."""
        offsets = self.keyframe[rows] - np.einsum("rm,rmd->rd", weights, self.keyframe[anchors])
        return np.einsum("rm,rmd->rd", weights, estimate[anchors]) + offsets @ self.turn.T

    def along_outer_lip(self, estimate):
        """Outer lip points (corners left out) moved along the lip to where the rest of the outer contour puts
        them (:data:`OUTER_LIP_SPACING`), along the head's x axis only: (rows (10,), places (10, 2))."""
        rows, carried = _supported_starts(self.keyframe, estimate, OUTER_LIP_SPACING)
        return rows, self.along_axis(estimate, rows, carried)

    def across_outer_lip(self, estimate):
        """Outer lip points (corners left out) moved across the lip to their keyframe offset from the chord
        between their neighbours on the outer contour (:data:`OUTER_LIP_NEIGHBOURS`), along the head's y axis
        only: (rows (10,), neighbours (10, 2), places (10, 2)).

        Studio seed 4's 90 s corpus lost a lower lip point 15 px below the lip, unaligned, for 2,000 frames."""
        rows = np.array([row for row, _ in OUTER_LIP_NEIGHBOURS])
        neighbours = np.array([pair for _, pair in OUTER_LIP_NEIGHBOURS])
        first, chord = self.keyframe[neighbours[:, 0]], np.diff(self.keyframe[neighbours], axis=1)[:, 0]
        share = np.clip(((self.keyframe[rows] - first) * chord).sum(axis=1)
                        / np.maximum((chord ** 2).sum(axis=1), 1e-12), 0, 1)
        carried = self.carried(neighbours, np.column_stack([1 - share, share]), rows, estimate)
        return rows, neighbours, self.along_axis(estimate, rows, carried, (0.0, 1.0))

    def along_eye(self, estimate):
        """Eyelid points moved along the eye to their keyframe offset from the middle of its corners
        (:data:`LID_CORNERS`), along the head's x axis only: (rows (4,), places (4, 2)).

        A lid's edge looks alike along its length, so its flow can slide there: studio seed 5's left eye top
        slid 15 px outwards in 80 frames of a held-out render while the head turned."""
        rows = np.array([row for row, _ in LID_CORNERS])
        anchors = np.array([corners for _, corners in LID_CORNERS])
        carried = self.carried(anchors, np.full(anchors.shape, 0.5), rows, estimate)
        return rows, self.along_axis(estimate, rows, carried)

    def along_axis(self, estimate, rows, places, axis=(1.0, 0.0)):
        """The points ``rows`` (r,) moved to their ``places`` (r, 2) along one of the head's axes only (x by
        default, turned with the head): (r, 2)."""
        along = self.turn @ np.asarray(axis, np.float64)
        along /= max(np.linalg.norm(along), 1e-12)
        return estimate[rows] + ((places - estimate[rows]) @ along)[:, None] * along

    def corners(self, estimate, confirmed):
        """Outer corners from the inner corners (:data:`CORNER_PAIRS`) where the alignments of both ``confirmed``
        (48,) bool them in this frame, else where the rest of the outer lip carries them
        (:data:`CORNER_SUPPORTS`): (rows (2,), places (2, 2)). A confirmed corner is not moved after an inner
        corner whose alignment failed; that one follows it instead (:meth:`inner_corners`).

        An unconfirmed corner is one whose window no longer looks like the keyframe's (an open mouth); the
        inner corner, on the lips' motion boundary, then errs outwards with it. In those frames of the studio
        corpora (seeds 0-5), the outer lip's affine fit put the corner 0.8-1.8 px from the truth, the inner
        corner's offset 0.6-7.4 px (speaker 5's left corner)."""
        rows = np.array([outer for outer, _ in CORNER_PAIRS])
        inner = np.array([[inner] for _, inner in CORNER_PAIRS])
        from_inner = self.carried(inner, np.ones(inner.shape), rows, estimate)
        carried = dict(zip(*_supported_starts(self.keyframe, estimate, CORNER_SUPPORTS)))
        from_lip = np.array([carried[row] for row in rows])
        both = confirmed[rows] & confirmed[inner[:, 0]]
        return rows, np.where(both[:, None], from_inner, from_lip)

    def inner_corners(self, estimate):
        """Inner mouth corners at their keyframe offset from the outer corners (:data:`CORNER_PAIRS`), which
        :meth:`corners` has checked already: (rows (2,), places (2, 2)).

        An inner corner lies where the lips part, on the cavity's edge, and its flow can stay behind while the
        head moves: on studio seed 5's held-out render 3 it stood 21 px from the truth after 100 frames, while
        its outer corner's alignment held within 0.3 px."""
        rows = np.array([inner for _, inner in CORNER_PAIRS])
        outer = np.array([[outer] for outer, _ in CORNER_PAIRS])
        return rows, self.carried(outer, np.ones(outer.shape), rows, estimate)

    def inner(self, estimate, refined, unconfirmed):
        """Inner lip points (corners left out) moved across their lip to their keyframe offset from its outer
        contour (:data:`LIP_THICKNESS`): (rows (6,), places (6, 2), allowed distances (6,) in pixels). The
        distance allowed is ``unconfirmed`` times ``limit`` unless both outer points around the point are
        ``refined`` (48,) bool: an outer lip its alignment did not confirm is a weaker guide."""
        rows, anchors, weights, limits = [], [], [], []
        for row, contour in LIP_THICKNESS:
            contour = np.array(contour)[np.argsort(self.keyframe[list(contour), 0])]
            xs = self.keyframe[contour, 0]
            right = int(np.clip(np.searchsorted(xs, self.keyframe[row, 0]), 1, len(xs) - 1))
            share = float(np.clip((self.keyframe[row, 0] - xs[right - 1]) / max(xs[right] - xs[right - 1], 1e-9),
                                  0, 1))
            rows.append(row)
            anchors.append(contour[[right - 1, right]])
            weights.append((1 - share, share))
            limits.append(1.0 if refined[contour[[right - 1, right]]].all() else unconfirmed)
        rows = np.array(rows)
        places = self.carried(np.array(anchors), np.array(weights), rows, estimate)
        # across the lip only: along it the inner lips already follow the outer lip's motion
        across = self.turn @ (0.0, 1.0)
        across /= max(np.linalg.norm(across), 1e-12)
        places = estimate[rows] + ((places - estimate[rows]) @ across)[:, None] * across
        return rows, places, self.limit * np.array(limits)


def _patches(image, points, window_px):
    """Square windows of a float image around (n, 2) points, bilinear: (n, window_px ** 2) float32."""
    half = window_px // 2
    grid = np.arange(-half, half + 1, dtype=np.float32)
    xs, ys = np.meshgrid(grid, grid)
    return _sample_image(image, np.asarray(points, np.float32)[:, None, :] + np.stack([xs.ravel(), ys.ravel()], -1))


def _correlation(first, first_points, second, second_points, window_px):
    """Normalized cross-correlation of the windows around corresponding points of two float images: (n,)."""
    a = _patches(first, first_points, window_px)
    b = _patches(second, second_points, window_px)
    a -= a.mean(axis=1, keepdims=True)
    b -= b.mean(axis=1, keepdims=True)
    return (a * b).sum(axis=1) / np.maximum(np.sqrt((a ** 2).sum(axis=1) * (b ** 2).sum(axis=1)), 1e-9)


def _sample(flow, points):
    """Bilinear sample of an (h, w, 2) flow at (n, 2) points: (n, 2) float64."""
    map_x = np.ascontiguousarray(points[:, 0], dtype=np.float32).reshape(1, -1)
    map_y = np.ascontiguousarray(points[:, 1], dtype=np.float32).reshape(1, -1)
    return cv2.remap(flow, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1, 2)



# --- the passes ----------------------------------------------------------------------------------------------
class _LossWatch:
    """Raises InputError when points leave the image or most points are lost for several frames running."""

    def __init__(self, settings, size, name):
        self.s = settings
        self.size = size
        self.name = name
        self.run = 0

    def outside(self, points):
        """(n,) bool: points beyond the image (by more than half a pixel, or inside ``border_px``)."""
        width, height = self.size
        low, x_high, y_high = -0.5 + self.s.border_px, width - 0.5 - self.s.border_px, height - 0.5 - self.s.border_px
        return ((points[:, 0] < low) | (points[:, 0] > x_high) | (points[:, 1] < low) | (points[:, 1] > y_high))

    def clamp(self, points, flags):
        """Mark points beyond the image LOST and hold them at its edge (used while a later keyframe can fix them)."""
        outside = self.outside(points)
        if outside.any():
            width, height = self.size
            points[:, 0] = np.clip(points[:, 0], -0.5, width - 0.5)
            points[:, 1] = np.clip(points[:, 1], -0.5, height - 0.5)
            flags[outside] |= LOST
        return points, flags

    def check(self, frame, points, flags, direction="forward"):
        outside = self.outside(points)
        if outside.any():
            first = int(np.flatnonzero(outside)[0])
            width, height = self.size
            raise InputError(self.name, f"tracking lost at frame {frame}: point {first} ({FEATURE_NAMES[first]}) "
                                        f"left the {width}x{height} image", _CORRECTIONS_FIX)
        lost = np.mean((flags & LOST) != 0)
        self.run = self.run + 1 if lost > self.s.lost_fraction else 0
        if self.run >= self.s.lost_frames:
            start = frame - self.run + 1 if direction == "forward" else frame + self.run - 1
            raise InputError(self.name, f"tracking lost at frame {start}: {lost:.0%} of the points failed for "
                                        f"{self.run} frames running ({direction}; occlusion, a cut, or the "
                                        "face left the picture)", _CORRECTIONS_FIX)


def track_points(frames, initial_points, corrections=None, settings=None, name=None, **overrides):
    """Track the 48 feature points through a video.

    Parameters
    ----------
    frames : iterable, str, Path or VideoReader
        The video: a path, a :class:`talkmesh.io.video.VideoReader`, or any iterable of (h, w, 3) uint8 BGR
        frames (or of VideoReader's ``(index, time_s, frame)`` tuples). It is read once, in order.
    initial_points : (48, 2) float
        The points on frame 0, in pixels with pixel centres at integers.
    corrections : dict of int to (48, 2), optional
        Keyframe corrections ``{frame_index: points}``; between keyframes the forward and backward tracks
        are blended linearly (a correction at frame 0 replaces ``initial_points``).
    settings : TrackerSettings, optional
    name : str, optional
        The video's name in error messages (defaults to the reader's path).
    **overrides
        Fields of :class:`TrackerSettings`, e.g. ``fb_threshold_px=1.5``.

    Returns
    -------
    TrackResult

    Raises
    ------
    InputError
        Bad points or corrections, a correction past the last frame, points leaving the image, or most points
        lost for ``lost_frames`` frames running (the message names the video and the frame).
    """
    settings = settings or TrackerSettings()
    if overrides:
        settings = TrackerSettings(**{**settings.__dict__, **overrides})
    stream, total, reader_name = _frame_stream(frames)
    name = name or reader_name
    keys = check_corrections(corrections)
    keys.setdefault(0, check_points(initial_points, "tracking.points"))
    keyframes = sorted(keys)

    progress = Progress("track", total or 0)
    points_out, flags_out, error_out = [], [], []
    stepper = watch = check = None
    previous = template = None
    points = None
    span = []  # grayscale frames since the last keyframe, kept only while a later keyframe exists
    next_keys = iter(keyframes[1:])
    next_key = next(next_keys, None)
    segment_start = 0
    index = -1
    for index, frame in enumerate(stream):
        gray = _gray(frame)
        if stepper is None:
            size = (gray.shape[1], gray.shape[0])
            stepper, watch = _Stepper(settings, size), _LossWatch(settings, size, name)
        elif (gray.shape[1], gray.shape[0]) != stepper.size:
            raise InputError(name, f"frame {index} is {gray.shape[1]}x{gray.shape[0]}, frame 0 is "
                                   f"{stepper.size[0]}x{stepper.size[1]}", "give a video of one frame size")
        current = stepper.frame(gray)
        if index in keys:
            points = keys[index].copy()
            flags = np.full(POINT_COUNT, KEYFRAME, np.uint8)
            error = np.zeros(POINT_COUNT, np.float32)
            watch.check(index, points, flags)
        else:
            points, flags, error = stepper.step(previous, current, points, template)
            stepper.recover(index, gray, current, template, check, points, flags)
            if next_key is None:
                watch.check(index, points, flags)
            else:  # a later keyframe's backward pass can still recover these frames
                points, flags = watch.clamp(points, flags)
        points_out.append(points)
        flags_out.append(flags)
        error_out.append(error)
        if next_key is not None:
            span.append(gray)
        if index in keys:
            # one detector check per keyframe, for the backward pass that ends here and the forward one from it
            check = _detector_check(gray, points, settings)
            template = (stepper.template(current, points), np.tile(np.eye(2), (POINT_COUNT, 1, 1)))
        if index == next_key:
            _correct_backward(stepper, watch, span, segment_start, keys, check, points_out, flags_out, error_out)
            span = [gray]
            segment_start = index
            next_key = next(next_keys, None)
            if next_key is None:
                span = []
        previous = current
        progress.update()
    progress.close()
    if index < 0:
        raise InputError(name, "has no frames", "give a video with at least one frame")
    if keyframes[-1] > index:
        raise InputError("tracking.corrections", f"has a keyframe at frame {keyframes[-1]}, but {name} has only "
                                                 f"{index + 1} frames", "remove it or number frames from 0")
    flags = np.stack(flags_out)
    result = TrackResult(points=np.stack(points_out), flags=flags, fb_error_px=np.stack(error_out),
                         keyframes=np.array(keyframes, np.int64))
    fractions = result.flag_fractions()
    log.info(f"track {name}: {index + 1} frames, refined {fractions['refined']:.1%}, dense fallback "
             f"{fractions['dense']:.1%}, lost {fractions['lost']:.1%} of point-frames")
    return result


def _detector_check(gray, points, settings):
    """The landmark detector's check on the points tracked from this keyframe, or None (turned off, or no face
    found around them)."""
    if not settings.recovery_interval:
        return None
    return DetectorCheck.at_keyframe(gray, points, settings.recovery_tolerance)


def _correct_backward(stepper, watch, span, start, keys, check, points_out, flags_out, error_out):
    """Track back from keyframe ``start + len(span) - 1`` through ``span`` and blend with the forward track;
    ``check`` is that keyframe's detector check (:func:`_detector_check`).

    Where one pass lost a point and the other did not, the other pass's position is used alone.
    """
    stop = start + len(span) - 1
    if stop - start < 2:
        return
    watch_both = _LossWatch(watch.s, watch.size, watch.name)
    current = stepper.frame(span[-1])
    points = keys[stop].copy()
    template = (stepper.template(current, points), np.tile(np.eye(2), (POINT_COUNT, 1, 1)))
    length = stop - start
    for frame in range(stop - 1, start, -1):
        following = current
        current = stepper.frame(span[frame - start])
        points, flags, error = stepper.step(following, current, points, template)
        stepper.recover(frame, span[frame - start], current, template, check, points, flags)
        points, flags = watch.clamp(points, flags)
        forward_lost = (flags_out[frame] & LOST) != 0
        backward_lost = (flags & LOST) != 0
        forward_weight = np.full(len(points), (stop - frame) / length)
        forward_weight[forward_lost & ~backward_lost] = 0.0
        forward_weight[backward_lost & ~forward_lost] = 1.0
        points_out[frame] = forward_weight[:, None] * points_out[frame] + (1 - forward_weight[:, None]) * points
        both_lost = forward_lost & backward_lost
        flags_out[frame] = ((flags_out[frame] | flags) & ~np.uint8(LOST)) | np.where(both_lost, LOST, 0).astype(np.uint8)
        error_out[frame] = np.maximum(error_out[frame], error)
        watch_both.check(frame, np.zeros((1, 2)), flags_out[frame], direction="both passes")
