"""The 48 facial feature points: their order, names and the regions the bounding-box ratios use.

The order follows the image from the viewer's left to right the way the 68-point (iBUG / Multi-PIE)
convention does: "right" means the subject's right, which appears on the left of a frontal image.
"""
import math

import numpy as np

from talkmesh.core.errors import InputError

FEATURE_NAMES = (
    # eyes, 4 each: outer corner, top of the upper lid, inner corner, bottom of the lower lid
    "right_eye_outer", "right_eye_top", "right_eye_inner", "right_eye_bottom",
    "left_eye_inner", "left_eye_top", "left_eye_outer", "left_eye_bottom",
    # brows, 3 each, from the viewer's left to right
    "right_brow_outer", "right_brow_middle", "right_brow_inner",
    "left_brow_inner", "left_brow_middle", "left_brow_outer",
    # nose
    "nose_bridge", "nose_tip", "nose_right_wing", "nose_left_wing",
    # outer lip contour, 12: right corner, upper lip left to right, left corner, lower lip right to left
    "lip_outer_right_corner", "lip_outer_upper_1", "lip_outer_upper_2", "lip_outer_upper_middle",
    "lip_outer_upper_4", "lip_outer_upper_5", "lip_outer_left_corner", "lip_outer_lower_5",
    "lip_outer_lower_4", "lip_outer_lower_middle", "lip_outer_lower_2", "lip_outer_lower_1",
    # inner lip contour, 8: right corner, upper left to right, left corner, lower right to left
    "lip_inner_right_corner", "lip_inner_upper_1", "lip_inner_upper_middle", "lip_inner_upper_3",
    "lip_inner_left_corner", "lip_inner_lower_3", "lip_inner_lower_middle", "lip_inner_lower_1",
    # jaw and cheeks, 10: along the face from the viewer's left cheek round the chin, then below the lip
    "right_cheek", "right_jaw_upper", "right_jaw", "right_chin", "chin",
    "left_chin", "left_jaw", "left_jaw_upper", "left_cheek", "below_lower_lip",
)
assert len(FEATURE_NAMES) == 48

FEATURE_INDEX = {name: index for index, name in enumerate(FEATURE_NAMES)}

# The four regions whose bounding boxes give the image-to-mesh scale ratios (algorithms.md 4.2).
RIGHT_EYE = tuple(range(0, 4))
LEFT_EYE = tuple(range(4, 8))
MOUTH = tuple(range(18, 38))
FACE = tuple(range(48))

EYES_AND_BROWS = tuple(range(0, 14))
LIPS_JAW_AND_CHIN = tuple(range(18, 48))  # the lips, cheeks, jaw line and chin: what speech moves

OUTER_LIP = tuple(range(18, 30))
INNER_LIP = tuple(range(30, 38))
INNER_LIP_UPPER_MIDDLE = FEATURE_INDEX["lip_inner_upper_middle"]
INNER_LIP_LOWER_MIDDLE = FEATURE_INDEX["lip_inner_lower_middle"]
MOUTH_CORNERS = (FEATURE_INDEX["lip_outer_right_corner"], FEATURE_INDEX["lip_outer_left_corner"])
EYE_OUTER_CORNERS = (FEATURE_INDEX["right_eye_outer"], FEATURE_INDEX["left_eye_outer"])


def inner_gap_px(points):
    """(T,) the mouth opening of (T, 48, 2) image points: lower minus upper inner-lip middle point, vertically, in
    pixels."""
    points = np.asarray(points)
    return points[:, INNER_LIP_LOWER_MIDDLE, 1] - points[:, INNER_LIP_UPPER_MIDDLE, 1]


def feature_region(index):
    """The ratio region of feature point ``index``: 'right_eye', 'left_eye', 'mouth' or 'face'."""
    if index in RIGHT_EYE:
        return "right_eye"
    if index in LEFT_EYE:
        return "left_eye"
    if index in MOUTH:
        return "mouth"
    return "face"


def point_factors(point_weights, where="meshik.point_weights"):
    """Per-point factors from a ``{feature name: factor >= 0}`` mapping: (48,) list of float (1 for points not
    named), or None when the mapping is empty or None.

    Raises
    ------
    InputError
        Naming ``where`` for an unknown name, a factor that is not a number >= 0, or every point at 0.
    """
    if not point_weights:
        return None
    factors = [1.0] * len(FEATURE_NAMES)
    for name, factor in point_weights.items():
        if name not in FEATURE_INDEX:
            raise InputError(where, f"names {name!r}, which is not a feature point",
                             "use names of talkmesh.core.features.FEATURE_NAMES, e.g. lip_inner_right_corner")
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not math.isfinite(factor) or factor < 0:
            raise InputError(where, f"gives {name} the factor {factor!r}", "give a number >= 0 (0 frees the point)")
        factors[FEATURE_INDEX[name]] = float(factor)
    if not any(factors):
        raise InputError(where, "frees every point", "keep some points at a factor above 0")
    return factors
