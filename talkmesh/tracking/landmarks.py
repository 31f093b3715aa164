"""First-frame points found by a face landmark detector instead of the user's clicks.
"""
import cv2
import numpy as np

from talkmesh.core.errors import InputError

# MediaPipe Face Mesh landmark ids for the 48 points, in FEATURE_NAMES order. MediaPipe's contour points are
# not the anatomical definitions of a rig's feature vertices, so each id is the face-mesh landmark (irises
# left out: they move with the gaze) that fell nearest the rig's projected feature vertex on ten frames of the
# demo corpus, except the left cheek, which takes the mirror (352) of the right cheek's landmark (the nearest
# was 454, at the temple on a real face). On the demo's held-out renders they lie 6.0 px (2.8% of the
# inter-ocular distance) from the true points, where a first anatomical guess (outer contour for the jaw, nose
# tip 1, wings 129/358) was 12.0.
MEDIAPIPE_LANDMARKS = (
    130, 159, 173, 145, 398, 386, 359, 374,                  # eyes
    46, 223, 55, 285, 296, 276,                              # brows
    168, 4, 220, 440,                                        # nose
    61, 39, 0, 11, 267, 269, 292, 405, 314, 17, 84, 181,     # outer lips
    61, 81, 13, 311, 308, 403, 14, 178,                      # inner lips
    123, 138, 169, 140, 175, 369, 365, 288, 352, 200,        # jaw, cheeks, below the lower lip
)


def initial_points_automatic(frame, where="tracking.points"):
    """The 48 points on a frontal face frame found by MediaPipe Face Mesh, if MediaPipe is installed.

    This is an optional path for real videos without clicked points; the mapping from MediaPipe's 478
    landmarks to the 48 points (:data:`MEDIAPIPE_LANDMARKS`) is approximate, so check the result on the
    frame before relying on it.

    Parameters
    ----------
    frame : (h, w, 3) uint8
        BGR image.

    Returns
    -------
    (48, 2) float64
        Pixels, pixel centres at integers.

    Raises
    ------
    InputError
        If MediaPipe is not installed, or it finds no face.
    """
    try:
        import mediapipe
    except ImportError:
        raise InputError(where, "is null, and finding the points automatically needs MediaPipe, which is not "
                                "installed",
                         "pip install talkmesh[mediapipe] (mediapipe==0.10.14, which ships its face models), "
                         "or give the 48 points as a JSON file in `tracking.points`") from None
    frame = np.asarray(frame)
    height, width = frame.shape[:2]
    with mediapipe.solutions.face_mesh.FaceMesh(static_image_mode=True, refine_landmarks=True,
                                                max_num_faces=1) as face_mesh:
        found = face_mesh.process(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    if not found.multi_face_landmarks:
        raise InputError(where, "is null and MediaPipe found no face on the first frame",
                         "give the 48 points as a JSON file in `tracking.points`, or start the video on a "
                         "frontal, well-lit face")
    landmarks = found.multi_face_landmarks[0].landmark
    # MediaPipe's normalized coordinates run from the image's edge (0) to edge (1)
    return np.array([[landmarks[i].x * width - 0.5, landmarks[i].y * height - 0.5] for i in MEDIAPIPE_LANDMARKS])
