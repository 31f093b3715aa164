"""Recovery from drift: the face landmark detector as a coarse check that never drifts.

The tracker (:mod:`talkmesh.tracking.tracker`) is precise while it holds, a third to half a pixel on the
studio's renders, but a point it loses can stay lost: on studio speaker 5's corpus the left mouth corner's
alignment stopped being confirmed at frame 74, its shape prior (the inner corner, which follows the outer lip,
which follows the corners) carried it along, and by frame 1,000 the mouth was tracked half its width. The mouth
error then was 19 px mean, 69 px at the 99th percentile, and the corpus animation solved from it was worse than
the neutral mesh.

The detector (:mod:`talkmesh.tracking.landmarks`) is coarse, 3 to 6 px on the studio's mouths once its
own offset from the tracked points at the keyframe is taken away (that offset is its bias on this face: the
iBUG points are not quite the 48 points' places), but it is the same on every frame. So every
``recovery_interval`` frames it is run on the face's box (found on the keyframe, then carried with the head),
its points are moved by their keyframe offsets, turned and scaled with the head, and a tracked point further
from that place than ``recovery_tolerance`` inter-ocular distances is taken for lost: it is aligned with the
keyframe again from there, or put there. The tolerance, 0.15, lies above the detector's worst error on the
studio's corpora of speakers 1 and 5 (0.11 of the inter-ocular distance; at 0.08 both tracks got worse, 0.34 to
0.45 px and 0.71 to 0.92 px): on speaker 1, whose track holds, no point-frame is further, and a collapsed mouth
is 0.2 to 0.4 away. On GRID speaker s1's 49 corpus takes one point-frame of 176,400 was recovered, on his
five test videos none.
"""
import numpy as np

from talkmesh.tracking.landmarks import detect_face_boxes, detect_landmarks, interocular_px, landmarks_to_points
from talkmesh.tracking.point_sets import HEAD_POINTS


class DetectorCheck:
    """The detector's places for the 48 points of later frames, from a keyframe.

    Parameters
    ----------
    gray : (h, w) uint8
        The keyframe.
    points : (48, 2) float
        The keyframe's points, pixels.
    tolerance : float
        The distance, in keyframe inter-ocular distances, beyond which a tracked point is taken for lost.
    box : (4,) float
        ``left, top, right, bottom`` of the face on the keyframe, as the detector found it.

    Attributes
    ----------
    limit : float
        ``tolerance`` in pixels.
    """

    def __init__(self, gray, points, tolerance, box):
        self.head = np.asarray(points, np.float64)[list(HEAD_POINTS)]
        self.box = np.asarray(box, np.float64).reshape(2, 2)  # (left, top), (right, bottom)
        self.offsets = np.asarray(points, np.float64) - landmarks_to_points(detect_landmarks(gray, box))
        self.limit = float(tolerance * interocular_px(np.asarray(points, np.float64)))

    @classmethod
    def at_keyframe(cls, gray, points, tolerance):
        """The check from this keyframe, or None where the detector finds no face around the points (a
        video that is not of a face, a profile) or the tolerance is 0."""
        if not tolerance:
            return None
        points = np.asarray(points, np.float64)
        centre = points[list(HEAD_POINTS)].mean(axis=0)
        for box in detect_face_boxes(gray):
            if box[0] <= centre[0] <= box[2] and box[1] <= centre[1] <= box[3]:
                return cls(gray, points, tolerance, box)
        return None

    def places(self, gray, points, turn):
        """Where the detector puts the 48 points on this frame, or None where it is not the tracked face.

        Parameters
        ----------
        gray : (h, w) uint8
        points : (48, 2) float
            The tracked points of this frame (their head points place the face's box).
        turn : (2, 2) float
            The head's rotation and scale since the keyframe (the similarity of the head points).

        Returns
        -------
        (48, 2) float64 or None
        """
        points = np.asarray(points, np.float64)
        head = points[list(HEAD_POINTS)]
        key_centre, centre = self.head.mean(axis=0), head.mean(axis=0)
        corners = (self.box - key_centre) @ turn.T + centre
        box = np.concatenate([corners.min(axis=0), corners.max(axis=0)])
        places = landmarks_to_points(detect_landmarks(gray, box)) + self.offsets @ turn.T
        # a detection whose eyes and nose are not where the tracked ones are (which rarely drift) is not this face
        if np.median(np.linalg.norm(places[list(HEAD_POINTS)] - head, axis=1)) > self.limit / 2:
            return None
        return places
