"""A performance: speech with its timing, the face's blend weights and head pose per frame, and the truth.

The camera looks at the face from ``DISTANCE_CM``; the head sways like a person trying to hold still.
A vertex ``X`` of the rig (centimetres, rig frame) appears at ``camera.project(R[t] @ X + T[t])``.
"""
from dataclasses import dataclass

import numpy as np

from talkmesh.core.render import Camera
from talkmesh.corpus import espeak
from talkmesh.studio.articulation import performance_weights

FPS = 30000 / 1001
DISTANCE_CM = 55.0
PAUSE_S = 0.4
LEAD_S = 0.3
RIG_TO_CAMERA = np.diag([1.0, -1.0, -1.0])  # rig y up, z to the camera; camera y down, z forward
NECK_PIVOT_CM = np.array([0.0, -9.0, -8.0])  # the head turns about a point in the neck, in the rig frame


@dataclass
class Speech:
    """Audio with word and phone timing. ``phones`` and ``words`` are lists of (start_s, end_s, label)."""

    audio: np.ndarray
    sample_rate: int
    words: list
    phones: list
    sentences: list

    @property
    def duration_s(self):
        return len(self.audio) / self.sample_rate


def speak(sentences, voice="en-us"):
    """Synthesize sentences one after another with pauses between them, as one recording."""
    rate = 22050
    pieces, words, phones, clock = [np.zeros(int(LEAD_S * rate), np.float32)], [], [("SIL", 0.0)], LEAD_S
    for number, sentence in enumerate(sentences):
        utterance = espeak.synthesize(sentence, voice=voice)
        pieces.append(utterance.audio)
        words += [(clock + start, clock + end, word) for start, end, word in utterance.words]
        phones += [(phone, clock + start) for start, end, phone in utterance.arpabet()]
        clock += utterance.duration_s
        pause = PAUSE_S if number < len(sentences) - 1 else LEAD_S
        pieces.append(np.zeros(int(round(pause * rate)), np.float32))
        phones.append(("SIL", clock))
        clock += int(round(pause * rate)) / rate
    audio = np.concatenate(pieces)
    duration = len(audio) / rate
    timed, merged = [], []
    for (label, start), following in zip(phones, phones[1:] + [("SIL", duration)]):
        timed.append((start, following[1], label))
    for start, end, label in timed:  # join neighbouring silences and drop empty intervals
        if end - start <= 1e-6:
            continue
        if merged and label == "SIL" and merged[-1][2] == "SIL":
            merged[-1] = (merged[-1][0], end, "SIL")
        else:
            merged.append((start, end, label))
    return Speech(audio=audio, sample_rate=rate, words=words, phones=merged, sentences=list(sentences))


def head_motion(frame_count, fps, rng, max_rotation_deg=3.0, max_shift_px=8.0, focal_px=1.0):
    """Smooth sway: rotations (T, 3) in radians about x, y, z and shifts (T, 2) in centimetres."""
    times = np.arange(frame_count) / fps

    def sway(limit):
        signal = np.zeros(frame_count)
        for frequency in rng.uniform(0.04, 0.45, 3):
            signal += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * frequency * times + rng.uniform(0, 2 * np.pi))
        peak = np.abs(signal).max() if frame_count else 1.0
        return signal / max(peak, 1e-9) * limit * rng.uniform(0.6, 1.0)

    rotations = np.stack([np.radians(sway(max_rotation_deg)) for _ in range(3)], -1)
    shifts = np.stack([sway(max_shift_px) * DISTANCE_CM / focal_px for _ in range(2)], -1)
    return rotations, shifts


def rotation_matrix(angles):
    """Rotation from (3,) angles about x, then y, then z (radians). (3, 3)"""
    cx, cy, cz = np.cos(angles)
    sx, sy, sz = np.sin(angles)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def head_poses(rotations, shifts):
    """Rig-to-camera transforms. Returns R (T, 3, 3) and T (T, 3): ``X_camera = R @ X_rig + T``."""
    pivot = RIG_TO_CAMERA @ NECK_PIVOT_CM
    R = np.stack([rotation_matrix(angles) @ RIG_TO_CAMERA for angles in rotations])
    sway = np.stack([rotation_matrix(angles) for angles in rotations])
    T = pivot[None, :] - sway @ pivot + np.column_stack([shifts, np.full(len(shifts), DISTANCE_CM)])
    return R, T


def plane_homographies(camera, R, T, plane):
    """Homographies of a rig-frame plane, mapping its image in frame 0 to its image in frame t.

    Parameters
    ----------
    camera : Camera
    R, T : (T, 3, 3), (T, 3)
        Rig-to-camera transforms.
    plane : (2, 3)
        A point on the plane and its normal, rig frame.

    Returns
    -------
    (T, 3, 3) float64
        ``H[t]`` with ``H[t][2, 2] == 1`` and ``p_t ~ H[t] @ p_0``.
    """
    point, normal = plane
    first = np.cross(normal, [0.0, 1.0, 0.0])
    first /= np.linalg.norm(first)
    second = np.cross(normal, first)
    basis = np.stack([first, second], -1)  # (3, 2)
    G = np.einsum("ij,tjk->tik", camera.K,
                  np.concatenate([R @ basis, (R @ point + T)[:, :, None]], axis=2))
    H = G @ np.linalg.inv(G[0])
    return H / H[:, 2:3, 2:3]


def perform(rig, speech, camera, seed):
    """Everything the renderer and the truth need for one recording.

    Returns
    -------
    dict of arrays
        ``weights (T, k)``, ``R (T, 3, 3)``, ``T (T, 3)``, ``vertices (T, n, 3) float32``,
        ``points (T, 48, 2)``, ``homography (T, 3, 3)``, ``K (3, 3)``, ``frame_phone (T,)``, ``fps``.
    """
    rng = np.random.default_rng([seed, 5])
    frame_count = int(np.ceil(speech.duration_s * FPS - 1e-9))
    times = np.arange(frame_count) / FPS
    weights = performance_weights(speech.phones, times, rig.shape_names, rng)
    rotations, shifts = head_motion(frame_count, FPS, rng, focal_px=camera.K[0, 0])
    R, T = head_poses(rotations, shifts)
    vertices = rig.pose_sequence(weights)
    features = vertices[:, rig.feature_vertices]
    points = np.stack([camera.project(f @ r.T + t) for f, r, t in zip(features, R, T)])
    starts = np.array([p[0] for p in speech.phones])
    frame_phone = np.array([speech.phones[i][2] for i in np.searchsorted(starts, times, side="right") - 1])
    return {
        "weights": weights, "shape_names": np.array(rig.shape_names), "R": R, "T": T,
        "rotation_rad": rotations, "vertices": vertices.astype(np.float32), "points": points,
        "homography": plane_homographies(camera, R, T, rig.face_plane), "K": camera.K,
        "image_size": np.array(camera.size), "frame_phone": frame_phone, "fps": np.float64(FPS),
        "phone_start_s": starts, "phone_end_s": np.array([p[1] for p in speech.phones]),
        "phone_label": np.array([p[2] for p in speech.phones]),
        "word_start_s": np.array([w[0] for w in speech.words]), "word_end_s": np.array([w[1] for w in speech.words]),
        "word_label": np.array([w[2] for w in speech.words]),
        "duration_s": np.float64(speech.duration_s),
    }


def studio_camera(width, height):
    return Camera.default(width, height)
