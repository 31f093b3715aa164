"""Where the face is: OpenCV's face and eye cascades, the head mask and the mouth box derived from them.
"""
from pathlib import Path

import cv2
import numpy as np

from talkmesh.core.errors import InputError


def detect_face(frame):
    """Largest frontal face of an image, from OpenCV's bundled Haar cascades.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3) uint8

    Returns
    -------
    (4,) int64 or None
        Face box ``[x0, y0, x1, y1]``, or None when no face is found.
    """
    gray = cv2.equalizeHist(_gray(frame))
    min_side = max(24, min(gray.shape) // 6)
    for name in ("haarcascade_frontalface_default.xml", "haarcascade_frontalface_alt2.xml"):
        faces = _cascade(name).detectMultiScale(gray, scaleFactor=1.1, minNeighbors=5,
                                                minSize=(min_side, min_side))
        if len(faces):
            x, y, w, h = max(faces, key=lambda box: box[2] * box[3])
            return np.array([x, y, x + w, y + h], dtype=np.int64)
    return None


def detect_eyes(frame, face_box):
    """Eye boxes inside the upper half of a face box (Haar cascade), up to two.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3) uint8
    face_box : (4,) int

    Returns
    -------
    (k, 4) int64
        Eye boxes ``[x0, y0, x1, y1]`` in image pixels, k in 0..2, left to right.
    """
    x0, y0, x1, y1 = (int(value) for value in face_box)
    upper = cv2.equalizeHist(_gray(frame)[y0:y0 + (y1 - y0) // 2 + 1, x0:x1])
    side = max(8, (x1 - x0) // 10)
    eyes = _cascade("haarcascade_eye.xml").detectMultiScale(upper, 1.1, 3, minSize=(side, side))
    boxes = sorted((np.array([x0 + x, y0 + y, x0 + x + w, y0 + y + h]) for x, y, w, h in eyes),
                   key=lambda box: -(box[2] - box[0]) * (box[3] - box[1]))[:2]
    return np.array(sorted(boxes, key=lambda box: box[0]), dtype=np.int64).reshape(-1, 4)


def eye_boxes_from_face(face_box):
    """Where the eyes (with brows) lie in a frontal Haar face box, from average face proportions.

    Parameters
    ----------
    face_box : (4,) int

    Returns
    -------
    (2, 4) int64
        Left and right eye-and-brow boxes, image pixels.
    """
    x0, y0, x1, y1 = face_box
    width, height = x1 - x0, y1 - y0
    return np.array([[x0 + 0.14 * width, y0 + 0.20 * height, x0 + 0.46 * width, y0 + 0.52 * height],
                     [x0 + 0.54 * width, y0 + 0.20 * height, x0 + 0.86 * width, y0 + 0.52 * height]],
                    ).round().astype(np.int64)


def mouth_box(face_box, image_size=None):
    """The lower face (mouth, lips and jaw) of a frontal face box, from face proportions.

    Parameters
    ----------
    face_box : (4,) int
        ``[x0, y0, x1, y1]`` of a frontal face (Haar box: brows to chin).
    image_size : (width, height), optional
        Clip the box to the image.

    Returns
    -------
    (4,) int64
        ``[x0, y0, x1, y1]``: the middle 70 % of the face width, from 70 % of its height (below the nose)
        to 10 % below the box (the chin drops when the jaw opens).
    """
    x0, y0, x1, y1 = face_box
    width, height = x1 - x0, y1 - y0
    box = np.array([x0 + 0.15 * width, y0 + 0.70 * height, x0 + 0.85 * width, y0 + 1.10 * height])
    box = box.round().astype(np.int64)
    if image_size is not None:
        box = np.clip(box, 0, [image_size[0], image_size[1], image_size[0], image_size[1]])
    return box


def crop_box(image, box):
    """The part of an image inside a box.

    Parameters
    ----------
    image : (H, W) or (H, W, c) array
    box : (4,) int
        ``[x0, y0, x1, y1]``, clipped to the image.

    Returns
    -------
    (y1 - y0, x1 - x0, ...) array
        A view into ``image``.
    """
    height, width = image.shape[:2]
    x0, y0, x1, y1 = np.clip(np.asarray(box, dtype=np.int64), 0, [width, height, width, height])
    return image[y0:y1, x0:x1]


def head_mask(reference_frame_bgr, override=None, override_size=None, source=None):
    """Rigid head region of the reference frame: forehead, cheeks and nose, without eyes, mouth, background.

    The face box comes from a Haar cascade (it spans forehead to chin). The mask is its middle half in width
    and its top 66 % in height, without the eye-and-brow boxes (blinks, brow raises): forehead, nose and
    the inner cheeks remain. Below 66 % the upper lip and cheeks move with speech; the outer cheeks are
    the least planar part of the face (they shift against the nose when the head turns) and border on
    hair and background. On the GRID clips a homography fitted to tracked points in this mask leaves
    0.20 px mean residual, against 0.38 px for a mask 76 % wide reaching 70 % down. Detected eyes extend the
    proportional eye boxes when they fall elsewhere.

    Parameters
    ----------
    reference_frame_bgr : (H, W, 3) or (H, W) uint8
        The first frame, at the size the mask is wanted at (usually the analysis size).
    override : list of 4 numbers, or dict, optional
        From config ``stabilize.mask``: a face box ``[x0, y0, x1, y1]`` (eyes and mouth then follow from its
        proportions), or ``{"face": box, "exclude": [box, ...]}`` to give the excluded regions too.
    override_size : (width, height), optional
        Size of the image the override boxes are in (for example the video's size); default the frame's.
    source : str or Path, optional
        The video the frame came from, for the error message.

    Returns
    -------
    (H, W) bool

    Raises
    ------
    InputError
        When no face is found and no override is given, or the override is malformed.
    """
    frame = np.asarray(reference_frame_bgr)
    height, width = frame.shape[:2]
    where = str(source) if source is not None else "the reference frame"
    exclude = None
    if override is not None:
        face_box, exclude = _parse_override(override, where)
        if override_size is not None:
            scale = np.array([width / override_size[0], height / override_size[1]] * 2)
            face_box = (face_box * scale).round().astype(np.int64)
            exclude = None if exclude is None else (exclude * scale).round().astype(np.int64)
    else:
        face_box = detect_face(frame)
        if face_box is None:
            raise InputError(where, "no face found in the first frame",
                             "check that the video shows a frontal face, or set stabilize.mask in config.yaml to "
                             "a face box [x0, y0, x1, y1] in video pixels (or {face: box, exclude: [boxes]})")
    x0, y0, x1, y1 = face_box
    face_width, face_height = x1 - x0, y1 - y0
    mask = np.zeros((height, width), dtype=bool)
    mask[max(y0, 0):max(int(round(y0 + 0.66 * face_height)), 0),
         max(int(round(x0 + 0.25 * face_width)), 0):max(int(round(x1 - 0.25 * face_width)), 0)] = True
    if exclude is None:
        exclude = list(eye_boxes_from_face(face_box))
        if override is None:
            exclude += [_pad_box(box, 0.15) for box in detect_eyes(frame, face_box)]
        exclude.append(mouth_box(face_box))
    for box in exclude:
        bx0, by0, bx1, by1 = np.clip(box, 0, [width, height, width, height])
        mask[by0:by1, bx0:bx1] = False
    if mask.sum() < 200:
        raise InputError(where, f"the head mask has only {int(mask.sum())} pixels",
                         "set stabilize.mask in config.yaml to a larger face box [x0, y0, x1, y1]")
    return mask


def _parse_override(override, where):
    try:
        if isinstance(override, dict):
            face_box = np.asarray(override["face"], dtype=np.float64).reshape(4)
            exclude = np.asarray(override.get("exclude", []), dtype=np.float64).reshape(-1, 4)
        else:
            face_box, exclude = np.asarray(override, dtype=np.float64).reshape(4), None
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"{where} (stabilize.mask)", f"cannot read the mask override {override!r} ({error})",
                         "give a box [x0, y0, x1, y1] or {face: [x0, y0, x1, y1], exclude: [[x0, y0, x1, y1], ...]}"
                         ) from error
    if face_box[2] <= face_box[0] or face_box[3] <= face_box[1]:
        raise InputError(f"{where} (stabilize.mask)", f"face box {face_box.tolist()} is empty",
                         "give [x0, y0, x1, y1] with x1 > x0 and y1 > y0")
    return face_box.round().astype(np.int64), None if exclude is None else exclude.round().astype(np.int64)


def _pad_box(box, fraction):
    x0, y0, x1, y1 = box
    pad_x, pad_y = fraction * (x1 - x0), fraction * (y1 - y0)
    return np.array([x0 - pad_x, y0 - pad_y, x1 + pad_x, y1 + pad_y]).round().astype(np.int64)


def _cascade(name):
    if name not in _cascades:
        path = Path(cv2.data.haarcascades) / name
        classifier = cv2.CascadeClassifier(str(path))
        if classifier.empty():
            raise RuntimeError(f"OpenCV's Haar cascade {path} is missing or unreadable; reinstall opencv")
        _cascades[name] = classifier
    return _cascades[name]


_cascades = {}


def _gray(image):
    image = np.asarray(image)
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def _resize(image, size):
    image = np.asarray(image)
    if (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA)
