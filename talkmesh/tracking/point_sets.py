"""The 48 tracked points as data: flags, point groups, the track record, settings and their checks.
"""
import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_INDEX, FEATURE_NAMES, MOUTH, MOUTH_CORNERS, OUTER_LIP
from talkmesh.io.atomic import atomic_path

POINT_COUNT = len(FEATURE_NAMES)

# Flags per point and frame, a bit mask (0 means tracked by Lucas-Kanade and passed every check).
KEYFRAME = 1   # given: the initial points or a correction
REFINED = 2    # aligned with the keyframe's appearance (drift control)
DENSE = 4      # Lucas-Kanade failed or missed the forward-backward check; the dense flow was used
LOST = 8       # the dense flow failed its round trip too, or the patch has no texture: position unreliable
PRIOR = 16     # the position broke a mouth shape prior and no alignment was found near the prior's place
RECOVERED = 32  # the landmark detector found the point far from its track, which restarted there
FLAG_NAMES = {KEYFRAME: "keyframe", REFINED: "refined", DENSE: "dense", LOST: "lost", PRIOR: "prior",
              RECOVERED: "recovered"}

# Points on a motion boundary (x sign, y sign; image y down) are aligned with the keyframe on their own side
# only. The inner lip contour lies between a lip and the mouth cavity, teeth or tongue, which move
# differently and come and go, and at rest the upper and lower inner lip points nearly coincide; each
# keeps its own lip's side, further masked to lip-coloured pixels (see _window_weights). A mouth corner, inner
# or outer, keeps the side beyond the mouth: inside it the lips part and the cavity opens. An eyelid margin
# slides over the eyeball and covers it in a blink: it keeps the lid's side.
BOUNDARY_SIDES = {
    FEATURE_INDEX["right_eye_top"]: (0, -1), FEATURE_INDEX["left_eye_top"]: (0, -1),
    FEATURE_INDEX["right_eye_bottom"]: (0, 1), FEATURE_INDEX["left_eye_bottom"]: (0, 1),
    FEATURE_INDEX["lip_inner_right_corner"]: (-1, 0), FEATURE_INDEX["lip_inner_left_corner"]: (1, 0),
    FEATURE_INDEX["lip_outer_right_corner"]: (-1, 0), FEATURE_INDEX["lip_outer_left_corner"]: (1, 0),
    FEATURE_INDEX["lip_inner_upper_1"]: (0, -1), FEATURE_INDEX["lip_inner_upper_middle"]: (0, -1),
    FEATURE_INDEX["lip_inner_upper_3"]: (0, -1), FEATURE_INDEX["lip_inner_lower_3"]: (0, 1),
    FEATURE_INDEX["lip_inner_lower_middle"]: (0, 1), FEATURE_INDEX["lip_inner_lower_1"]: (0, 1),
}
# A point that lost its feature (an inner lip point that slid onto the other lip as the lips met) would never
# find it again from its own prediction, so each inner lip point is also aligned from where the lip it sits on
# puts it: an affine fit of that lip's outer contour motion since the keyframe (the inner corners follow the
# whole outer contour). The better-correlating alignment wins.
_UPPER_LIP = (*range(18, 25),)
_LOWER_LIP = (*range(24, 30), 18, FEATURE_INDEX["below_lower_lip"])
# Each outer corner with the rest of the outer lip: where that lip's motion since the keyframe (an affine fit)
# carries it.
CORNER_SUPPORTS = tuple(((corner,), tuple(i for i in OUTER_LIP if i not in MOUTH_CORNERS)) for corner in MOUTH_CORNERS)
SUPPORTS = (
    ((FEATURE_INDEX["lip_inner_upper_1"], FEATURE_INDEX["lip_inner_upper_middle"],
      FEATURE_INDEX["lip_inner_upper_3"]), _UPPER_LIP),
    ((FEATURE_INDEX["lip_inner_lower_3"], FEATURE_INDEX["lip_inner_lower_middle"],
      FEATURE_INDEX["lip_inner_lower_1"]), _LOWER_LIP),
    ((FEATURE_INDEX["lip_inner_right_corner"], FEATURE_INDEX["lip_inner_left_corner"]), OUTER_LIP),
    *CORNER_SUPPORTS,
    *(((point,), tuple(i for i in range(38, 47) if i != point)) for point in range(38, 47)),
    ((FEATURE_INDEX["right_eye_top"], FEATURE_INDEX["right_eye_bottom"]), (0, 2, 8, 9, 10)),
    ((FEATURE_INDEX["left_eye_top"], FEATURE_INDEX["left_eye_bottom"]), (4, 6, 11, 12, 13)),
)
# Shape priors (see the module docstring, step 3): each inner lip point keeps its keyframe offset from the
# point of its lip's outer contour at the same keyframe x (linear between the two outer points around it);
# each outer corner keeps its offset from the inner corner.
_UPPER_OUTER = (*range(18, 25),)
_LOWER_OUTER = (*range(24, 30), 18)
LIP_THICKNESS = (
    *((FEATURE_INDEX[name], _UPPER_OUTER) for name in ("lip_inner_upper_1", "lip_inner_upper_middle",
                                                        "lip_inner_upper_3")),
    *((FEATURE_INDEX[name], _LOWER_OUTER) for name in ("lip_inner_lower_3", "lip_inner_lower_middle",
                                                        "lip_inner_lower_1")),
)
# Along the lip, each outer lip point (corners left out) keeps the place an affine fit of the other outer
# points' motion since the keyframe gives it.
OUTER_LIP_SPACING = tuple(((row,), tuple(i for i in OUTER_LIP if i != row)) for row in OUTER_LIP
                          if row not in MOUTH_CORNERS)
# Across the lip, an outer lip point its alignment did not confirm, between two neighbours on the outer contour that
# were confirmed, keeps its keyframe offset from the chord between them.
_OUTER_CONTOUR = (*range(18, 30),)  # right corner, upper lip to the left corner, lower lip back
OUTER_LIP_NEIGHBOURS = tuple((row, (_OUTER_CONTOUR[k - 1], _OUTER_CONTOUR[(k + 1) % len(_OUTER_CONTOUR)]))
                             for k, row in enumerate(_OUTER_CONTOUR) if row not in MOUTH_CORNERS)
# Along the eye, each eyelid point keeps its keyframe offset from the middle of its eye's corners: a lid moves
# up and down over the eye, not along it.
LID_CORNERS = tuple((FEATURE_INDEX[f"{side}_eye_{lid}"], (FEATURE_INDEX[f"{side}_eye_outer"],
                                                          FEATURE_INDEX[f"{side}_eye_inner"]))
                    for side in ("right", "left") for lid in ("top", "bottom"))
CORNER_PAIRS = ((FEATURE_INDEX["lip_outer_right_corner"], FEATURE_INDEX["lip_inner_right_corner"]),
                (FEATURE_INDEX["lip_outer_left_corner"], FEATURE_INDEX["lip_inner_left_corner"]))
# Points that move with the head only: their similarity since the keyframe turns and scales the offsets. Unlike
# talkmesh.meshik.constraints.RIGID_POINTS (a 3D pose, where the nose tip's depth is least affine), a 2D similarity
# takes the nose tip and leaves out the cheeks, which a smile moves.
HEAD_POINTS = tuple(FEATURE_INDEX[name] for name in (
    "right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer", "nose_bridge", "nose_tip",
    "nose_right_wing", "nose_left_wing"))
# Aligned again from where the other head points carry them when their own alignment fails: a blink can drag them
# along the eye.
INNER_EYE_CORNERS = (FEATURE_INDEX["right_eye_inner"], FEATURE_INDEX["left_eye_inner"])
# The lips move fastest (up to 10 px a frame when they close on a "b"): their alignment starts a pyramid
# level coarser.
MOUTH_POINTS = MOUTH + (FEATURE_INDEX["below_lower_lip"],)
# In a blink an eyelid margin moves up to 6 px a frame while the eye under it stays, then disappears: a full
# window sees two motions and fails. The lid's side of the window moves with the lid.
EYELIDS = tuple(FEATURE_INDEX[name] for name in ("right_eye_top", "right_eye_bottom", "left_eye_top",
                                                 "left_eye_bottom"))
PAIRED_LIDS = EYELIDS[2:] + EYELIDS[:2]  # the other eye's same lid, for each of EYELIDS

_CORRECTIONS_FIX = ("add keyframes to `tracking.corrections` ({frame_index: 48 [x, y] points}) just before "
                    "and after the frames where tracking fails, or cut the video there")


@dataclass
class TrackResult:
    """Tracked points of one video.

    Attributes
    ----------
    points : (T, 48, 2) float64
        Point positions in pixels, pixel centres at integers.
    flags : (T, 48) uint8
        Bit mask of :data:`KEYFRAME`, :data:`REFINED`, :data:`DENSE`, :data:`LOST`.
    fb_error_px : (T, 48) float32
        Forward-backward error of the estimate used (0 on keyframes; the larger of the two passes'
        between keyframes).
    keyframes : (k,) int64
        Frames whose points were given (0 and the corrections).
    """

    points: np.ndarray
    flags: np.ndarray
    fb_error_px: np.ndarray
    keyframes: np.ndarray

    @property
    def status(self):
        """(T, 48) bool: True where the position is trustworthy (not ``LOST``)."""
        return (self.flags & LOST) == 0

    def flag_fractions(self):
        """Fraction of point-frames carrying each flag, by flag name."""
        return {name: float(np.mean((self.flags & bit) != 0)) for bit, name in FLAG_NAMES.items()}

    def save(self, path):
        """Write the result as an npz (``points``, ``flags``, ``fb_error_px``, ``keyframes``, ``names``)."""
        with atomic_path(path) as temporary:
            with open(temporary, "wb") as stream:
                np.savez(stream, points=self.points, flags=self.flags, fb_error_px=self.fb_error_px,
                         keyframes=self.keyframes, names=np.array(FEATURE_NAMES))


@dataclass
class TrackerSettings:
    """Parameters of :func:`track_points`; the defaults were measured on the demo's 640x480 renders."""

    window_px: int = 21
    levels: int = 3
    iterations: int = 15
    epsilon_px: float = 0.01
    fb_threshold_px: float = 1.0
    dense_preset: int = cv2.DISOPTICAL_FLOW_PRESET_FAST
    template_levels: int = 1
    mouth_template_levels: int = 2
    min_template_correlation: float = 0.9
    template_radius_px: float = 15.0
    along_edge_radius_px: float = 2.0
    boundary_windows: bool = True
    lip_band: float = 0.5
    lost_fb_px: float = 3.0
    min_correlation: float = 0.2
    min_texture: float = 2.0
    lost_fraction: float = 0.5
    lost_frames: int = 5
    border_px: float = 0.0
    support_restarts: bool = True
    shape_tolerance: float = 0.025
    unconfirmed_shape_factor: float = 2.0
    unconfirmed_corner_factor: float = 0.0
    outer_lip_spacing: float = 1.0
    outer_lip_across: float = 2.0
    lid_spacing: float = 1.0
    lid_windows: bool = True
    recovery_interval: int = 5
    recovery_tolerance: float = 0.15




def check_points(points, where, expected=POINT_COUNT):
    """Validate an (expected, 2) array of finite pixel coordinates; return it as float64.

    Raises
    ------
    InputError
        Naming ``where`` when the shape is wrong or a value is not finite.
    """
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(where, "is not a list of [x, y] number pairs",
                         f"give {expected} points as [[x, y], ...] in pixels") from None
    if array.ndim != 2 or array.shape[1] != 2:
        raise InputError(where, f"has shape {array.shape}, not ({expected}, 2)",
                         f"give {expected} points as [[x, y], ...] in pixels")
    if len(array) != expected:
        raise InputError(where, f"has {len(array)} points, the tracker needs {expected}",
                         f"give all {expected} points in the order of talkmesh.core.features.FEATURE_NAMES")
    bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if len(bad):
        names = ", ".join(FEATURE_NAMES[i] if expected == POINT_COUNT else str(i) for i in bad[:4])
        raise InputError(where, f"has non-finite coordinates (NaN or infinity) at point {int(bad[0])} ({names})",
                         "click or re-export those points")
    return array


def load_points(path, expected=POINT_COUNT, image_size=None, video=None):
    """Read feature points from a JSON file: ``{"points": [[x, y], ...]}`` or a plain ``[[x, y], ...]``.

    Parameters
    ----------
    path : str or Path
    expected : int
        How many points the file must hold.
    image_size : (int, int), optional
        ``(width, height)`` of the frame the points are for: the file's own ``image_size`` entry (written with
        points found by the face detector) must match it, and every point must lie inside it.
    video : str or Path, optional
        The video of that frame, for the message.

    Returns
    -------
    (expected, 2) float64
        Pixels, pixel centres at integers.

    Raises
    ------
    InputError
        If the file is missing, is not JSON, or holds the wrong number of points or a NaN, or points for
        another frame size than ``image_size``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "does not exist", "check `tracking.points` (or the drive's `points`)")
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(path, f"is not valid JSON ({error})",
                         'write it as {"points": [[x, y], ...]} with one [x, y] per feature point') from None
    size = value.get("image_size") if isinstance(value, dict) else None
    if isinstance(value, dict):
        if "points" not in value:
            raise InputError(path, f"has no \"points\" entry (keys: {', '.join(map(str, value)) or 'none'})",
                             'write it as {"points": [[x, y], ...]}')
        value = value["points"]
    if not isinstance(value, list) or any(not isinstance(p, (list, tuple)) for p in value):
        raise InputError(path, "\"points\" is not a list of [x, y] pairs", 'write it as {"points": [[x, y], ...]}')
    if any(v is None for p in value for v in p):
        raise InputError(path, "has null coordinates", "click or re-export the missing points")
    points = check_points(value, path, expected)
    if image_size is not None:
        _check_frame_size(points, size, image_size, path, video)
    return points


def _check_frame_size(points, file_size, image_size, path, video):
    """Refuse points made for another frame size: the file's ``image_size`` differs, or a point is off the frame."""
    width, height = (int(v) for v in image_size)
    frame = f"the {width}x{height} frame{f' of {video}' if video else ''}"
    fix = "give the points clicked on this video's first frame, or set the points to null to find them automatically"
    if file_size is not None and [int(v) for v in file_size] != [width, height]:
        raise InputError(path, f"holds points for a {file_size[0]}x{file_size[1]} frame, not {frame}", fix)
    outside = np.flatnonzero((points[:, 0] < -0.5) | (points[:, 0] > width - 0.5) | (points[:, 1] < -0.5)
                             | (points[:, 1] > height - 0.5))
    if outside.size:
        first = int(outside[0])
        name = FEATURE_NAMES[first] if len(points) == POINT_COUNT else f"point {first}"
        raise InputError(path, f"has {outside.size} points outside {frame}, the first {name} at "
                               f"({points[first, 0]:g}, {points[first, 1]:g}): they were made for another frame size",
                         fix)


def check_corrections(corrections, where="tracking.corrections"):
    """Validate keyframe corrections: a mapping of frame index to (48, 2) points. Returns {int: array}."""
    if corrections is None:
        return {}
    if not hasattr(corrections, "items"):
        raise InputError(where, "is not a mapping of frame index to points", "give {frame_index: [[x, y], ...]}")
    checked = {}
    for key, points in corrections.items():
        try:
            frame = int(key)
        except (TypeError, ValueError):
            raise InputError(where, f"has the key {key!r}, which is not a frame index",
                             "use frame numbers (0-based) as keys") from None
        if frame < 0 or str(frame) != str(key).strip() and not isinstance(key, (int, np.integer)):
            raise InputError(where, f"has the key {key!r}, which is not a frame index",
                             "use frame numbers (0-based) as keys")
        checked[frame] = check_points(points, f"{where}[{frame}]")
    return checked
