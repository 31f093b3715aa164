"""Tracking a whole clip: a drive video, the corpus video, or the synthesized face of an utterance.
"""
import dataclasses
import itertools
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import log
from talkmesh.corpus.homography import scale_homographies, stabilize_points
from talkmesh.corpus.stabilize import estimate_head_motion
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.video import VideoReader
from talkmesh.tracking.landmarks import detect_face_boxes, initial_points_automatic
from talkmesh.tracking.point_sets import LOST, load_points
from talkmesh.tracking.tracker import track_points

FACE_SEARCH_S = 5.0
"""How far into a drive video the first frame with a face is looked for (the detector takes 0.1-0.3 s a frame)."""


def track_video(video_path, out_path, points_path=None, reference_video=None, reference_points_path=None,
                corrections=None, analysis_size=(320, 240), head_motion_path=None):
    """Track the 48 points through a video and remove its head motion.

    The first frame's points come from ``points_path``, or are carried over from a reference frame whose
    points are known (the corpus's first frame and the user's clicks) by tracking from it to this video's
    first frame when the two videos have one frame size (the same camera), or else are found automatically
    by the face landmark detector (:func:`talkmesh.tracking.landmarks.initial_points_automatic`). Writes ``out_path`` (npz): ``points (T, 48, 2)`` as tracked, ``stabilized_points`` (head
    motion removed: where each point would be in frame 0's head pose), ``homographies (T, 3, 3)`` at the
    video's size, ``flags``, ``fb_error_px``, ``fps`` and ``image_size`` (width, height).

    ``head_motion_path`` gives the video's head motion when it is known already (the corpus's
    ``head_motion.npz``: ``homographies (T, 3, 3)`` at its ``analysis_size``); otherwise it is estimated.

    Without ``points_path``, a video whose first frames show no face (a fade from black, a damaged start: GRID
    s1's ``lrarzn`` begins with 12 grey frames of undecoded blocks) is tracked from the first frame the landmark
    detector finds a face on within :data:`FACE_SEARCH_S`; the frames before it hold that frame's points, flagged
    ``LOST``, and its head pose, with a warning.
    """
    reader = VideoReader(video_path)
    lead, first = (0, next(iter(reader))[2]) if points_path is not None else first_face_frame(video_path)
    if points_path is not None:
        initial = load_points(points_path, image_size=reader.size, video=video_path)
    elif reference_video is not None and next(iter(VideoReader(reference_video)))[2].shape == first.shape:
        initial = carry_points_over(reference_video, reference_points_path, first, video_path)
    else:
        initial = initial_points_automatic(first, where=f"the drive points of {video_path}")
    if lead:
        log.warning(f"{video_path}: the landmark detector finds no face on its first {lead} frames; they hold the "
                    f"points and head pose of frame {lead}, where tracking starts")

    def frames():
        return itertools.islice((frame for _, _, frame in VideoReader(video_path)), lead, None)

    keys = {int(frame) - lead: np.asarray(points, dtype=np.float64) for frame, points in (corrections or {}).items()
            if int(frame) >= lead}
    result = track_points(frames(), initial, corrections=keys or None, name=str(video_path))
    result = held_before(result, lead)
    if head_motion_path is None:
        motion = estimate_head_motion(frames(), analysis_size=analysis_size, frame_count=reader.frame_count - lead,
                                      source=str(video_path))
        homographies = np.concatenate([np.repeat(motion.homographies[:1], lead, axis=0), motion.homographies])
    else:
        motion = read_npz(head_motion_path, "estimate the head motion again",
                          keys=("homographies", "analysis_size"))
        homographies, analysis_size = motion["homographies"], tuple(int(v) for v in motion["analysis_size"])
        if len(homographies) != len(result.points):
            raise InputError(head_motion_path, f"holds {len(homographies)} frames, {video_path} "
                                               f"{len(result.points)}",
                             "estimate the head motion again from this video", stale=head_motion_path)
    _write_track(out_path, result.points, result.flags, result.fb_error_px,
                 scale_homographies(homographies, analysis_size, reader.size), reader.fps, reader.size)


def first_face_frame(video_path, within_s=FACE_SEARCH_S):
    """The first frame of a video's first ``within_s`` seconds on which the landmark detector finds a face:
    ``(index, (H, W, 3) uint8 frame)``; ``(0, first frame)`` when it finds none there (the points' own checks
    then name the video)."""
    reader = VideoReader(video_path)
    first = None
    for index, time_s, frame in reader:
        if first is None:
            first = frame
        if time_s > within_s:
            break
        if len(detect_face_boxes(frame)):
            return index, frame
    return 0, first


def held_before(result, lead):
    """A track of a video's frames from ``lead`` on, with ``lead`` frames before it holding its first frame's
    points (flagged ``LOST``, no forward-backward error): a TrackResult of the whole video."""
    if not lead:
        return result
    return dataclasses.replace(
        result, points=np.concatenate([np.repeat(result.points[:1], lead, axis=0), result.points]),
        flags=np.concatenate([np.full((lead, *result.flags.shape[1:]), LOST, result.flags.dtype), result.flags]),
        fb_error_px=np.concatenate([np.zeros((lead, *result.fb_error_px.shape[1:]), result.fb_error_px.dtype),
                                    result.fb_error_px]),
        keyframes=np.asarray(result.keyframes) + lead)


def _write_track(out_path, points, flags, fb_error_px, homographies, fps, size, **extra):
    """The track npz: the points (T, 48, 2) as tracked and with the head motion (T, 3, 3, at the video's
    ``size``) removed, the tracker's flags and forward-backward errors, ``fps``, ``image_size`` and ``extra``."""
    write_npz(out_path, {"points": points, "stabilized_points": stabilize_points(points, homographies),
                         "homographies": homographies, "flags": flags, "fb_error_px": fb_error_px,
                         "fps": np.float64(fps), "image_size": np.asarray(size, np.int64), **extra})


def track_corpus(info_path, out_path, points_path, head_motion_path, corrections=None):
    """Track the 48 points through the corpus from the points of its first frame: the corpus's own animation.

    One video is tracked whole (:func:`track_video`, its head motion the stabilize stage's). A corpus of many takes
    (``info.json`` lists ``clips``) is tracked take by take, so no track runs across a cut: the first take from the
    given points, every other from them carried over onto its first frame by tracking from the corpus's first
    frame (one camera: `carry_points_over`), as a drive video of the corpus's size is. Writes what
    :func:`track_video` writes, the takes one after the other; ``corrections`` are keyed by corpus frame.

    Parameters
    ----------
    info_path : str or Path
        The digitized corpus's ``info.json``: ``source`` (the first take), and ``clips`` with ``source``,
        ``start_frame``, ``frame_count`` for a corpus of many takes.
    out_path, points_path, head_motion_path : str or Path
        As for :func:`track_video`; the head motion covers the whole corpus.
    corrections : dict of int to (48, 2), optional
    """
    from talkmesh.corpus.digitize import read_info

    info = read_info(info_path)
    if not info.get("clips"):
        track_video(info["source"], out_path, points_path=points_path, corrections=corrections,
                    head_motion_path=head_motion_path)
        return
    motion = read_npz(head_motion_path, "estimate the head motion again", keys=("homographies", "analysis_size"))
    homographies, analysis_size = motion["homographies"], tuple(int(v) for v in motion["analysis_size"])
    if len(homographies) != info["frame_count"]:
        raise InputError(head_motion_path, f"holds {len(homographies)} frames, the corpus {info['frame_count']} "
                                           f"({info_path})", "estimate the head motion again from this corpus",
                         stale=head_motion_path)
    reference_video = info["clips"][0]["source"]
    size = VideoReader(reference_video).size
    keys = {int(frame): np.asarray(points, dtype=np.float64) for frame, points in (corrections or {}).items()}
    parts = []
    for number, clip in enumerate(info["clips"]):
        video, start = clip["source"], clip["start_frame"]
        if number == 0:
            initial = load_points(points_path, image_size=size, video=video)
        else:
            initial = carry_points_over(reference_video, points_path, next(iter(VideoReader(video)))[2], video)
        take_keys = {frame - start: points for frame, points in keys.items()
                     if start <= frame < start + clip["frame_count"]}
        parts.append(track_points(VideoReader(video), initial, corrections=take_keys or None, name=str(video)))
    _write_track(out_path, *(np.concatenate([getattr(part, name) for part in parts])
                             for name in ("points", "flags", "fb_error_px")),
                 scale_homographies(homographies, analysis_size, size), info["fps"], size,
                 clip_starts=np.array([clip["start_frame"] for clip in info["clips"]], np.int64))


def carry_points_over(reference_video, reference_points_path, frame, video_path):
    """The reference frame's 48 points moved onto ``frame`` by tracking from one to the other. (48, 2)"""
    if reference_video is None or reference_points_path is None:
        raise InputError(video_path, "has no points for its first frame",
                         "give drive.<name>.points, a JSON file with the 48 points of its first frame")
    reference = next(iter(VideoReader(reference_video)))[2]
    if reference.shape != frame.shape:
        raise InputError(video_path, f"is {frame.shape[1]}x{frame.shape[0]}, the corpus {reference.shape[1]}x"
                         f"{reference.shape[0]}, so the corpus points cannot be carried over",
                         "give drive.<name>.points, a JSON file with the 48 points of its first frame")
    points = load_points(reference_points_path, image_size=reference.shape[1::-1], video=reference_video)
    return track_points([reference, frame], points, name=str(video_path)).points[1]


def track_synthesized(face, out_path, points_path, info_path, fps=None, track_size=None):
    """Track the 48 points through a synthesized face video, which shows the stabilized corpus head.

    Its first frame shares the corpus reference frame's head, so the user's clicks carry over. The frames are
    enlarged (bicubic) to ``track_size`` for tracking and the points are mapped back to the face video's
    pixels: the tracker's windows, tolerances and pyramid were measured at the corpus video's size, and on the
    corpus's own sentences tracking at it gave the lower end-to-end lip error (issue 5's speech notes).
    Writes ``out_path`` like :func:`track_video` (``points`` in the face video's pixels, ``fb_error_px``
    scaled to them; ``stabilized_points`` equal ``points``: the head is already still).

    Parameters
    ----------
    face : str, Path or iterable of (h, w, 3) uint8
        The face video, or its frames (:func:`talkmesh.mmm.paste.pasted_frames`: the pictures before H.264, whose
        compression costs the tracker accuracy), at the corpus's analysis size.
    fps : float, optional
        The frame rate; needed when ``face`` is frames (a video gives its own).
    track_size : (int, int), optional
        Width and height to track at; defaults to the corpus video's size (``source_size`` in ``info_path``).
    """
    import json

    import cv2

    info = json.loads(Path(info_path).read_text())
    source = np.array(info["source_size"], float)
    if isinstance(face, (str, Path)):
        reader = VideoReader(face)
        fps, name, frames = reader.fps, str(face), (frame for _, _, frame in reader)
    elif fps is None:
        raise ValueError("track_synthesized: give fps with frames")
    else:
        name, frames = "the synthesized face frames", iter(face)
    first = next(frames, None)
    if first is None or tuple(first.shape[1::-1]) != tuple(info["analysis_size"]):
        size = "no frames" if first is None else f"{first.shape[1]}x{first.shape[0]}"
        raise InputError(name, f"has {size}, the corpus analysis size is {info['analysis_size'][0]}x"
                               f"{info['analysis_size'][1]} ({info_path})",
                         "synthesize the mouth again from the current corpus",
                         stale=face if isinstance(face, (str, Path)) else None)
    size = np.array(first.shape[1::-1], float)
    target = np.array(info["source_size"] if track_size is None else track_size, float)
    scale = target / size

    def enlarged():
        for frame in itertools.chain([first], frames):
            yield (frame if (scale == 1).all()
                   else cv2.resize(frame, tuple(int(v) for v in target), interpolation=cv2.INTER_CUBIC))

    initial = (load_points(points_path) + 0.5) * (target / source) - 0.5  # pixel centres as cv2.resize maps them
    result = track_points(enlarged(), initial, name=name)
    points = (result.points + 0.5) / scale - 0.5
    write_npz(out_path, {"points": points, "stabilized_points": points,
                         "homographies": np.repeat(np.eye(3)[None], len(points), axis=0),
                         "flags": result.flags, "fb_error_px": (result.fb_error_px / scale.mean()).astype(np.float32),
                         "fps": np.float64(fps), "image_size": size.astype(np.int64)})
