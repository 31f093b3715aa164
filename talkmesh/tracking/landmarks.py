"""First-frame points found by a face landmark detector instead of the user's clicks.

The 48 feature points on a face image come from dlib's 68-point (iBUG 300-W) shape predictor.

The detector is dlib's HOG frontal face detector, the landmarks ``shape_predictor_68_face_landmarks.dat`` as the
``face-recognition-models`` package ships it, so nothing is downloaded at run time. Each of the 48 points of
:data:`talkmesh.core.features.FEATURE_NAMES` is one iBUG landmark, or the mean of two, chosen by what the name means
(:data:`IBUG68_SOURCES`), except the nose tip, refitted (:data:`IBUG68_REFIT`) to points placed by eye on ten real
GRID frames (``tests/data/grid_eye_points.json``).

dlib returns whole-pixel landmarks; the shape predictor is run on the face region enlarged
:data:`PREDICTOR_UPSCALE` times, so the points come back on a finer grid (its rounding otherwise shows as
frame-to-frame jitter), at about a millisecond more per face.
"""
import functools
import importlib.util
import os

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_NAMES
from talkmesh.io.records import write_json
from talkmesh.io.video import VideoReader

LANDMARK_COUNT = 68
POINT_COUNT = 48

# iBUG-68 landmark ids (0-based) for each of the 48 points, in FEATURE_NAMES order; a point given two ids is
# their mean. "right" is the subject's right, on the image's left, in both schemes.
IBUG68_SOURCES = (
    (36,), (37, 38), (39,), (40, 41),                          # right eye: outer, top, inner, bottom
    (42,), (43, 44), (45,), (46, 47),                          # left eye: inner, top, outer, bottom
    (17,), (19,), (21,), (22,), (24,), (26,),                  # brows: outer, middle, inner; inner, middle, outer
    (27,), (30,), (31,), (35,),                                # nose: bridge, tip, right and left wing
    (48,), (49,), (50,), (51,), (52,), (53,),                  # outer lips: right corner, upper 1 to 5
    (54,), (55,), (56,), (57,), (58,), (59,),                  # left corner, lower 5 to 1
    (60,), (61,), (62,), (63,), (64,), (65,), (66,), (67,),    # inner lips: right corner, upper, left, lower
    (1,), (4,), (6,), (7,), (8,), (9,), (10,), (12,), (15,),   # jaw: right cheek, round the chin, left cheek
    (57, 8),                                                   # below the lower lip: half way from lip to chin
)
assert len(IBUG68_SOURCES) == POINT_COUNT

# Points whose iBUG source sat off the points placed by eye on ten GRID frames (tests/data/grid_eye_points.json),
# as weights of landmarks summing to 1 (so the point moves with the face under any affine map). The nose tip: iBUG
# 30 sat 3.7 px (5.5% of the inter-ocular distance) above the middle of the nose ball on average, 4.0 px away;
# 0.3 of the way to the nose's base (33) is the least-squares fit (0.296), 1.46 px away (1.53 px leaving each
# frame out of the fit in turn). The other points placed by eye showed no offset that one mirror-symmetric
# mapping could take out (see tests/test_landmarks.py).
IBUG68_REFIT = {
    "nose_tip": {30: 0.7, 33: 0.3},
}

IBUG68_TO_POINTS = np.zeros((POINT_COUNT, LANDMARK_COUNT))
for _point, _sources in enumerate(IBUG68_SOURCES):
    IBUG68_TO_POINTS[_point, list(_sources)] = 1.0 / len(_sources)
for _name, _weights in IBUG68_REFIT.items():
    IBUG68_TO_POINTS[FEATURE_NAMES.index(_name)] = 0.0
    IBUG68_TO_POINTS[FEATURE_NAMES.index(_name), list(_weights)] = list(_weights.values())
assert np.allclose(IBUG68_TO_POINTS.sum(axis=1), 1.0)
IBUG68_TO_POINTS.setflags(write=False)

PREDICTOR_UPSCALE = 4
MODEL_FILE = "shape_predictor_68_face_landmarks.dat"


def model_path():
    """Path of the 68-point shape predictor inside the installed face-recognition-models package.

    The package is located without importing it: its ``__init__`` imports ``pkg_resources``, which recent
    setuptools no longer provides.

    Returns
    -------
    str
        Path of ``shape_predictor_68_face_landmarks.dat``.

    Raises
    ------
    FileNotFoundError
        If face-recognition-models is not installed or lacks the file.
    """
    spec = importlib.util.find_spec("face_recognition_models")
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    for location in locations:
        path = os.path.join(location, "models", MODEL_FILE)
        if os.path.isfile(path):
            return path
    raise FileNotFoundError(f"{MODEL_FILE} not found: install face-recognition-models (a talkmesh dependency)")


@functools.cache
def _dlib_models():
    """(face detector, shape predictor), loaded once per process (the predictor takes about 1.5 s)."""
    import dlib

    return dlib.get_frontal_face_detector(), dlib.shape_predictor(model_path())


def _gray(frame):
    """(h, w) uint8 C-contiguous grey image of a (h, w, 3) BGR, (h, w, 1) or (h, w) uint8 frame."""
    frame = np.asarray(frame)
    if frame.dtype != np.uint8:
        raise ValueError(f"frame has dtype {frame.dtype}; give uint8")
    if frame.ndim == 3 and frame.shape[2] == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    elif frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    elif frame.ndim != 2:
        raise ValueError(f"frame has shape {frame.shape}; give (h, w, 3) BGR or (h, w) grey")
    return np.ascontiguousarray(frame)


def detect_face_boxes(frame_bgr, upsample=1):
    """Frontal faces on a frame, best first.

    Parameters
    ----------
    frame_bgr : (h, w, 3) uint8, or (h, w) uint8 grey
        The image.
    upsample : int
        How many times the HOG detector doubles the image first; 1 finds faces down to about 40 px wide.

    Returns
    -------
    (n, 4) float64
        ``left, top, right, bottom`` in pixels, ordered by detector score, highest first; (0, 4) if none.
    """
    detector, _ = _dlib_models()
    rectangles, scores, _ = detector.run(_gray(frame_bgr), upsample, 0.0)
    order = np.argsort(scores)[::-1]
    return np.array([[rectangles[i].left(), rectangles[i].top(), rectangles[i].right(), rectangles[i].bottom()]
                     for i in order], dtype=np.float64).reshape(-1, 4)


def detect_landmarks(frame_bgr, box=None, upsample=1):
    """The 68 iBUG landmarks of the best-scoring face on a frame.

    Parameters
    ----------
    frame_bgr : (h, w, 3) uint8, or (h, w) uint8 grey
        The image.
    box : (4,) float, optional
        ``left, top, right, bottom`` of the face, to skip the detector (for example a box from an earlier frame).
    upsample : int
        Passed to :func:`detect_face_boxes`.

    Returns
    -------
    (68, 2) float64 or None
        Pixels, pixel centres at integers; None if no face was found.
    """
    import dlib

    gray = _gray(frame_bgr)
    if box is None:
        boxes = detect_face_boxes(gray, upsample)
        if len(boxes) == 0:
            return None
        box = boxes[0]
    left, top, right, bottom = (float(v) for v in box)
    # run the predictor on the face region enlarged, so its whole-pixel output is a fraction of a source pixel
    margin = 0.5 * max(right - left, bottom - top)
    x0, y0 = max(int(left - margin), 0), max(int(top - margin), 0)
    x1, y1 = min(int(right + margin) + 1, gray.shape[1]), min(int(bottom + margin) + 1, gray.shape[0])
    scale = PREDICTOR_UPSCALE
    region = cv2.resize(gray[y0:y1, x0:x1], None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    # cv2.resize maps pixel centres: source x = (x_big + 0.5) / scale - 0.5
    rectangle = dlib.rectangle(round((left - x0 + 0.5) * scale - 0.5), round((top - y0 + 0.5) * scale - 0.5),
                               round((right - x0 + 0.5) * scale - 0.5), round((bottom - y0 + 0.5) * scale - 0.5))
    _, predictor = _dlib_models()
    shape = predictor(np.ascontiguousarray(region), rectangle)
    big = np.array([[part.x, part.y] for part in shape.parts()], dtype=np.float64)
    return (big + 0.5) / scale - 0.5 + np.array([x0, y0])


def landmarks_to_points(landmarks):
    """iBUG-68 landmarks to the 48 feature points (FEATURE_NAMES order).

    Parameters
    ----------
    landmarks : (..., 68, 2) float64
        Pixels.

    Returns
    -------
    (..., 48, 2) float64
    """
    return np.einsum("pl,...lc->...pc", IBUG68_TO_POINTS, np.asarray(landmarks, dtype=np.float64))


def detect_face_points(frame_bgr, box=None, upsample=1):
    """The 48 feature points of the best-scoring frontal face on a frame, or None if there is none.

    No face is not an error here: the caller knows which file and setting to name in the message.

    Parameters
    ----------
    frame_bgr : (h, w, 3) uint8, or (h, w) uint8 grey
        The image, BGR as OpenCV reads it.
    box : (4,) float, optional
        ``left, top, right, bottom`` of the face, to skip the detector.
    upsample : int
        Passed to :func:`detect_face_boxes`.

    Returns
    -------
    (48, 2) float64 or None
        Pixels, pixel centres at integers, in FEATURE_NAMES order.
    """
    landmarks = detect_landmarks(frame_bgr, box, upsample)
    return None if landmarks is None else landmarks_to_points(landmarks)


def interocular_px(points):
    """Distance between the outer eye corners of (..., 48, 2) points: (...) float64 pixels."""
    points = np.asarray(points, dtype=np.float64)
    return np.linalg.norm(points[..., 0, :] - points[..., 6, :], axis=-1)


def initial_points_automatic(frame, where="tracking.points"):
    """The 48 points on a frontal face frame, found by the landmark detector (:func:`detect_face_points`).

    Parameters
    ----------
    frame : (h, w, 3) uint8
        BGR image.
    where : str
        The setting or file the points stand in for, for the error message.

    Returns
    -------
    (48, 2) float64
        Pixels, pixel centres at integers.

    Raises
    ------
    InputError
        If the detector finds no face.
    """
    points = detect_face_points(frame)
    if points is None:
        raise InputError(where, "is null and the face detector (dlib's frontal HOG detector) found no face on the "
                                f"first frame ({frame.shape[1]}x{frame.shape[0]})",
                         "give the 48 points as a JSON file, or start the video on a frontal, well-lit face at "
                         "least 80 px wide")
    return points


def write_first_frame_points(video_path, out_path):
    """Find the 48 points on a video's first frame and write them as a points file.

    Writes ``out_path`` (JSON): ``frame`` (0), ``names`` (FEATURE_NAMES), ``points`` (48 [x, y] pixels) and
    ``image_size`` ([width, height] of the video), the layout :func:`talkmesh.tracking.point_sets.load_points`
    reads.

    Raises
    ------
    InputError
        If the video cannot be read or the detector finds no face on its first frame; nothing is written.
    """
    reader = VideoReader(video_path)
    first = next(iter(reader))[2]
    points = initial_points_automatic(first, where=f"tracking.points (the first frame of {video_path})")
    write_json(out_path, {"frame": 0, "names": list(FEATURE_NAMES), "points": np.round(points, 3).tolist(),
                          "image_size": [int(first.shape[1]), int(first.shape[0])]})
