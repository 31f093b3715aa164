"""The corpus stages end to end: digitize a recording, label its frames with phones, remove head motion,
and compute the dense flow from the reference mouth image to every frame.

Each function reads and writes files so a workflow rule is a single call; the algorithms are in
:mod:`talkmesh.corpus.align`, :mod:`talkmesh.corpus.stabilize` and :mod:`talkmesh.corpus.flow`.
"""
import json
from fractions import Fraction

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress
from talkmesh.corpus import face_regions, flow, stabilize
from talkmesh.io import exr
from talkmesh.io.audio import extract_audio
from talkmesh.io.records import write_json, write_npz
from talkmesh.io.textgrid import read_frame_labels  # noqa: F401 (read here too)
from talkmesh.io.video import VideoReader, VideoWriter, video_frames

MIN_FRAMES = 2


def digitize(video_path, frames_path, info_path, audio_path, analysis_size):
    """Decode a recording into the lossless analysis-size video, its timing and 16 kHz mono audio.

    Parameters
    ----------
    video_path : str or Path
        Any video OpenCV or ffmpeg reads, or an image sequence.
    frames_path : str or Path
        ``.mkv``: the frames at ``analysis_size``, FFV1 (exact), streamed through, never all in memory.
    info_path : str or Path
        JSON: source size, exact frame rate, frame count and per-frame timestamps in seconds.
    audio_path : str or Path
        16 kHz mono WAV of the recording's sound.
    analysis_size : (int, int)
        (width, height) the later corpus stages work at.
    """
    reader = VideoReader(video_path)
    if reader.frame_count < MIN_FRAMES:
        raise InputError(video_path, f"has {reader.frame_count} frame(s)", "give a video of at least a few seconds")
    extract_audio(video_path, audio_path, sample_rate=16000)
    progress = Progress(f"digitize {video_path}", reader.frame_count)
    with VideoWriter(frames_path, reader.frame_rate, analysis_size, lossless=True) as writer:
        for _, _, frame in reader:
            writer.write(cv2.resize(frame, tuple(analysis_size), interpolation=cv2.INTER_AREA))
            progress.update()
    progress.close()
    info = {"source": str(video_path), "source_size": list(reader.size), "analysis_size": list(analysis_size),
            "fps": reader.fps, "frame_rate": str(Fraction(reader.frame_rate)), "frame_count": reader.frame_count,
            "timestamps_s": [round(float(t), 6) for t in reader.timestamps]}
    write_json(info_path, info)


def read_info(info_path):
    with open(info_path, encoding="utf-8") as stream:
        return json.load(stream)


def read_clip_starts(labels_path):
    """First frame of each take in the frame-phone TSV (:func:`talkmesh.io.textgrid.label_frames`): ``[0]`` without
    a clip column. (k,) int64"""
    with open(labels_path, encoding="utf-8") as stream:
        if "clip" not in next(stream).rstrip("\n").split("\t"):
            return np.zeros(1, np.int64)
        clips = [line.rstrip("\n").split("\t")[3] for line in stream]
    return np.array([0] + [i for i in range(1, len(clips)) if clips[i] != clips[i - 1]], dtype=np.int64)


def clip_starts(info):
    """First frame of each take of a digitized corpus, from its info (``[0]`` for one video). (k,) int64"""
    return np.array([clip["start_frame"] for clip in info.get("clips", [])] or [0], dtype=np.int64)


def stabilize_corpus(frames_path, info_path, motion_path, stabilized_path, mouth_path, mask=None,
                     method="dis_medium", robust="huber", max_iterations=3):
    """Remove head motion: one homography per frame against the first, the frames warped still, and the
    lower face cut out for the MMM.

    Writes ``motion_path`` (npz: ``homographies (T, 3, 3)`` at the analysis size mapping reference to frame
    coordinates, ``residuals (T,)``, ``mask (H, W)``, ``mouth_box (4,)`` x0, y0, x1, y1; for a corpus of many
    takes, or when a frame's fit diverged, also ``clip_starts (k,)`` and ``diverged (T,)``), and two lossless
    videos: the stabilized frames and the mouth crops. Each take is registered to the reference afresh.
    """
    info = read_info(info_path)
    size = tuple(info["analysis_size"])
    reference = next(video_frames(frames_path))
    head = face_regions.head_mask(reference, override=mask, source=info["source"])
    face = face_regions.detect_face(reference)
    if face is None:
        raise InputError(info["source"], "no face found in its first frame to place the mouth box",
                         "give a frontal video, or set stabilize.mask with a face box [x0, y0, x1, y1]")
    mouth = np.asarray(face_regions.mouth_box(face, size), dtype=np.int64)
    starts = clip_starts(info)
    motion = stabilize.estimate_head_motion(video_frames(frames_path), mask=head, analysis_size=size, method=method,
                                            robust=robust, max_iterations=max_iterations,
                                            frame_count=info["frame_count"], source=info["source"],
                                            clip_starts=starts)
    mouth_size = (int(mouth[2] - mouth[0]), int(mouth[3] - mouth[1]))
    progress = Progress("stabilize: warp frames still", info["frame_count"])
    with VideoWriter(stabilized_path, info["fps"], size, lossless=True) as still, \
            VideoWriter(mouth_path, info["fps"], mouth_size, lossless=True) as crops:
        for frame, homography in zip(video_frames(frames_path), motion.homographies):
            steady = stabilize.stabilize_frame(frame, homography)
            still.write(steady)
            crops.write(np.ascontiguousarray(face_regions.crop_box(steady, mouth)))
            progress.update()
    progress.close()
    arrays = {"homographies": motion.homographies, "residuals": motion.residuals,
              "iterations": motion.iterations, "mask": head, "mouth_box": mouth, "analysis_size": np.array(size)}
    if len(starts) > 1 or motion.diverged.any():  # one video that never diverged: the arrays it always had
        arrays.update(clip_starts=starts, diverged=motion.diverged)
    write_npz(motion_path, arrays)


def flow_chunk(mouth_path, chunk, chunks, out_path, method="dis_medium"):
    """Flows from the reference (first) mouth image to frames of one chunk, as a multi-part EXR.

    Chunk ``chunk`` of ``chunks`` covers frames ``[T * chunk // chunks, T * (chunk + 1) // chunks)``.
    """
    reader = VideoReader(mouth_path)
    start, stop = reader.frame_count * chunk // chunks, reader.frame_count * (chunk + 1) // chunks
    reference, flows = None, []
    progress = Progress(f"flow chunk {chunk + 1}/{chunks}", stop - start)
    for index, _, frame in reader:
        if index == 0:
            reference = flow.to_gray_u8(frame)
        if start <= index < stop:
            flows.append(flow.flow_to_reference(reference, frame, method=method))
            progress.update()
        if index >= stop - 1:
            break
    progress.close()
    exr.write_flow_chunk(out_path, np.stack(flows) if flows else np.zeros((0, 1, 1, 2), np.float32), start,
                         attributes={"method": method})


def read_flows(chunk_paths):
    """All flows of the corpus from its chunk files, in frame order. (T, h, w, 2) float32"""
    parts = [exr.read_flow_chunk(path, producer=exr.FLOW_FIX) for path in chunk_paths]
    return np.concatenate([flows for _, flows in parts])
