"""The synthesized mouth pasted back onto a head video: feathered crops, still stretches of the corpus head.
"""
import logging

import cv2
import numpy as np

from talkmesh.corpus.digitize import read_frame_labels
from talkmesh.io.video import VideoReader, VideoWriter
from talkmesh.mmm import morphable, paste, phones
from talkmesh.mmm.morphable import to_uint8_image

log = logging.getLogger("talkmesh")


def paste_mouth(frame, crop, box, feather_px=0.0, mask=None):
    """Put a synthesized crop back into its place in a stabilized frame.

    Parameters
    ----------
    frame : (H, W, 3) uint8
        A stabilized analysis-size frame (modified copy returned).
    crop : (h, w, 3) float32 in [0, 1] or uint8
    box : (4,) int
        ``x0, y0, x1, y1`` of the crop in the frame.
    feather_px : float
        Gaussian feathering of the mask's edge (0: hard paste of the whole box, or of ``mask``).
    mask : (h, w) bool, optional
        Where to paste (default the whole box).

    Returns
    -------
    (H, W, 3) uint8
    """
    x0, y0, x1, y1 = (int(v) for v in box)
    out = frame.copy()
    crop = crop if crop.dtype == np.uint8 else to_uint8_image(crop)
    alpha = np.ones(crop.shape[:2], np.float32) if mask is None else np.asarray(mask, np.float32)
    if feather_px > 0:
        alpha = cv2.GaussianBlur(alpha, (0, 0), feather_px) * alpha
    region = out[y0:y1, x0:x1].astype(np.float32)
    out[y0:y1, x0:x1] = np.clip(region + alpha[..., None] * (crop.astype(np.float32) - region) + 0.5, 0,
                                255).astype(np.uint8)
    return out


def pasted_frames(mouth_path, stabilized_path, motion_path, corpus_labels_path, feather_px=4.0):
    """The synthesized mouth pasted onto the stabilized corpus head, colours matched, frame by frame: the
    pictures of ``face.mp4`` before its H.264 compression.

    Yields
    ------
    (h, w, 3) uint8
        BGR frames at the analysis size, one per frame of ``mouth_path``.
    """
    from talkmesh.io.video import read_frames

    with np.load(motion_path) as motion:
        box = motion["mouth_box"]
    mouths = VideoReader(mouth_path)
    picks = phones.background_frames(read_frame_labels(corpus_labels_path), mouths.frame_count)
    backgrounds = dict(zip(np.unique(picks).tolist(), read_frames(stabilized_path, np.unique(picks))))
    x0, y0, x1, y1 = (int(v) for v in box)
    mask = morphable.mouth_mask((x1 - x0, y1 - y0))
    for (_, _, crop), pick in zip(mouths, picks):
        frame = backgrounds[int(pick)]
        region = frame[y0:y1, x0:x1].astype(np.float32)
        ring = ~mask  # the box outside the ellipse: skin the crop must blend into
        shift = region[ring].mean(axis=0) - crop[ring].astype(np.float32).mean(axis=0)
        matched = np.clip(crop.astype(np.float32) + shift, 0, 255).astype(np.uint8)
        yield paste.paste_mouth(frame, matched, box, feather_px=feather_px, mask=mask)


def paste_face(mouth_path, stabilized_path, motion_path, corpus_labels_path, audio_path, fps, out_path,
               feather_px=4.0):
    """The synthesized mouth pasted onto the stabilized corpus head, colours matched, with the utterance's
    audio: ``face.mp4`` (H.264 + AAC) at the analysis size (frames from :func:`pasted_frames`)."""
    import tempfile
    from pathlib import Path

    from talkmesh.core.progress import Progress
    from talkmesh.io.video import mux_audio

    progress = Progress(f"paste {Path(out_path).parent.name}", VideoReader(mouth_path).frame_count)
    with tempfile.TemporaryDirectory(dir=Path(out_path).parent) as scratch:
        picture = Path(scratch) / "picture.mp4"
        with VideoWriter(picture, fps, VideoReader(stabilized_path).size) as writer:
            for frame in pasted_frames(mouth_path, stabilized_path, motion_path, corpus_labels_path, feather_px):
                writer.write(frame)
                progress.update()
        progress.close()
        mux_audio(picture, audio_path, out_path)
