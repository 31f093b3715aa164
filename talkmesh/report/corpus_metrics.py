"""Measures of a real corpus, where there is no truth: stabilization by the stillness of rigid face points, and
the alignment against the word timing a corpus may come with (GRID's ``.align`` files).

Flat ``{"name": number}`` dictionaries for ``results/metrics/stabilize.json`` and ``align.json``.
"""
import numpy as np

from talkmesh.corpus import stabilize
from talkmesh.corpus.align import boundary_errors_ms
from talkmesh.corpus.digitize import clip_starts, read_info
from talkmesh.io.textgrid import Alignment, Segment, read_align, read_textgrid
from talkmesh.io.video import video_frames


def stabilize_jitter_metrics(frames_path, stabilized_path, motion_path, info_path):
    """Rigid points' frame-to-frame motion in the stabilized frames, beside the raw frames', and the motion's
    scale and shear.

    The points are corners in the head mask (forehead, nose bridge, cheeks, brows' edges), tracked by pyramidal
    LK from frame to frame within each take (`talkmesh.corpus.stabilize.frame_to_frame_jitter_px`). The
    instrument's own noise is LK on the first stabilized frame against itself moved by known sub-pixel shifts,
    both with Gaussian noise of the grey-level noise measured between consecutive stabilized frames (an upper
    bound: it holds what motion is left too).

    Returns
    -------
    dict
        ``rigid_jitter_stabilized_px`` and ``rigid_jitter_unstabilized_px`` (means over steps),
        their 95th percentiles, ``jitter_instrument_noise_px``, ``frame_noise_grey``, the homographies' scale
        range and largest anisotropy (at the mask's centre), frames that diverged, clips, frames, analysis size.
    """
    info = read_info(info_path)
    starts = clip_starts(info)
    with np.load(motion_path) as motion:
        mask, homographies = motion["mask"], motion["homographies"]
        diverged = int(motion["diverged"].sum()) if "diverged" in motion.files else 0
    stable = stabilize.frame_to_frame_jitter_px(video_frames(stabilized_path), mask, starts)
    raw = stabilize.frame_to_frame_jitter_px(video_frames(frames_path), mask, starts)
    reader = iter(video_frames(stabilized_path))
    first, second = next(reader), next(reader)
    difference = (stabilize._gray(second).astype(np.float64) - stabilize._gray(first).astype(np.float64))[mask]
    noise_grey = float(difference.std() / np.sqrt(2.0))
    instrument = stabilize.lk_noise_px(first, mask, noise_grey)
    rows, columns = np.nonzero(mask)
    scale, anisotropy = stabilize.homography_scale_shear(homographies, (columns.mean(), rows.mean()))
    return {"rigid_jitter_stabilized_px": float(stable.mean()),
            "rigid_jitter_stabilized_p95_px": float(np.percentile(stable, 95)),
            "rigid_jitter_unstabilized_px": float(raw.mean()),
            "rigid_jitter_unstabilized_p95_px": float(np.percentile(raw, 95)),
            "jitter_instrument_noise_px": instrument, "frame_noise_grey": noise_grey,
            "scale_min": float(scale.min()), "scale_max": float(scale.max()),
            "anisotropy_max": float(anisotropy.max()), "diverged_frames": diverged,
            "clips": int(len(starts)), "frames": int(len(homographies)),
            "analysis_width": int(info["analysis_size"][0]), "analysis_height": int(info["analysis_size"][1])}


def known_alignment_metrics(textgrid_path, info_path, tolerance_ms=40.0):
    """The corpus alignment's word boundaries against the clips' own word timing (``.align`` transcripts).

    Each clip's words are compared with its known timing on their own (times from the clip's start), pairs
    matched by label as in `talkmesh.corpus.align.boundary_errors_ms`.

    Returns
    -------
    dict
        ``word_boundaries_within_40ms`` (fraction; named after ``tolerance_ms``), the same without each clip's
        first word start and last word end (``inner_``: where speech begins out of silence and fades into it, the
        known timing of GRID is least sure: on clips starting with "lay" it begins up to 0.4 s before the voice),
        ``word_boundary_error_mean_ms``,
        ``..._median_ms``, ``..._max_ms``, the worst clip's mean error and its index, ``word_boundaries``,
        ``clips``.
    """
    info = read_info(info_path)
    alignment = read_textgrid(textgrid_path)
    fps = info["fps"]
    errors, inner, worst = [], [], (-1.0, -1)
    for number, clip in enumerate(info.get("clips", [])):
        if not (clip.get("transcript") or "").endswith(".align"):
            continue
        start_s, end_s = clip["start_frame"] / fps, (clip["start_frame"] + clip["frame_count"]) / fps
        words = [word for word in alignment.words if start_s <= word.start_s < end_s]
        known = read_align(clip["transcript"])
        shifted = Alignment(words=[Segment(word.start_s + start_s, word.end_s + start_s, word.label)
                                   for word in known.words], phones=[], duration_s=end_s)
        clip_errors = boundary_errors_ms(Alignment(words=words, phones=[], duration_s=end_s), shifted).words_ms
        errors.append(clip_errors)
        inner.append(clip_errors[1:-1])  # (start, end) per word in order: the speech's onset and offset left out
        if len(clip_errors) and clip_errors.mean() > worst[0]:
            worst = (float(clip_errors.mean()), number)
    if not errors:
        raise ValueError(f"{info_path}: no clip has a .align transcript to measure against")
    measured, errors, inner = len(errors), np.concatenate(errors), np.concatenate(inner)
    return {f"word_boundaries_within_{tolerance_ms:g}ms": float(np.mean(errors <= tolerance_ms)),
            f"inner_word_boundaries_within_{tolerance_ms:g}ms": float(np.mean(inner <= tolerance_ms)),
            "word_boundary_error_mean_ms": float(errors.mean()),
            "word_boundary_error_median_ms": float(np.median(errors)),
            "word_boundary_error_max_ms": float(errors.max()),
            "worst_clip_mean_error_ms": worst[0], "worst_clip": worst[1],
            "word_boundaries": int(len(errors)), "clips": measured}


def utterance_alignment_metrics(textgrid_path, align_path, tolerance_ms=40.0):
    """One utterance's alignment against its own word timing (a ``.align`` file), pairs matched by label as in
    `talkmesh.corpus.align.boundary_errors_ms`.

    Returns
    -------
    dict
        ``alignment_word_boundaries_within_40ms`` (fraction; named after ``tolerance_ms``),
        ``alignment_word_boundary_error_mean_ms``, ``..._max_ms`` and ``alignment_word_boundaries``.
    """
    errors = boundary_errors_ms(read_textgrid(textgrid_path), read_align(align_path)).words_ms
    return {f"alignment_word_boundaries_within_{tolerance_ms:g}ms": float(np.mean(errors <= tolerance_ms)),
            "alignment_word_boundary_error_mean_ms": float(errors.mean()),
            "alignment_word_boundary_error_max_ms": float(errors.max()),
            "alignment_word_boundaries": int(len(errors))}
