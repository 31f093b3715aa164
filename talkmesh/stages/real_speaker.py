"""The work of the real-speaker rules in ``workflow/rules/metrics.smk``: a real speaker's test sentences against a
landmark detector on their videos (:mod:`talkmesh.report.real_speaker`), read from and written to files. Apart from
the demo's measures (:mod:`talkmesh.stages.metrics`), so that each rule's code digest holds only what it runs."""
import json
from pathlib import Path

import numpy as np

from talkmesh.io.records import write_json


def metrics_real_sentence(paths, speech_fps, out_path):
    """Rule ``metrics_real_sentence``: one test sentence of a real speaker (an utterance with a drive video of the
    same name) against the landmark detector on its video, as :mod:`talkmesh.report.real_speaker` measures it.

    Parameters
    ----------
    paths : mapping of str to path
        ``video`` (the sentence's real video), ``speech_weights``, ``speech_labels`` (its frame phones),
        ``drive_weights``, ``drive_track``, ``examples``, ``corpus_weights``, ``corpus_labels``, and for the
        synthesized mouth ``morphable``, ``mouth`` (and the viseme-lookup baseline's ``baseline_mouth``),
        ``stabilized``, ``motion``, ``info``, ``points`` (the corpus's first-frame points),
        ``closure_thresholds`` (:func:`metrics_real_closure_thresholds`), and with ``known_timing`` (the sentence's
        own word timing, a ``.align`` file) its ``alignment`` (TextGrid) measured against it.
    speech_fps : float
        Frame rate of the speech meshes and the synthesized mouth.

    Returns
    -------
    dict
        Flat figures: speech, drive and mean-viseme lip opening against the detector's, speech against drive,
        tracking against the detector (% of the inter-ocular distance), the synthesized mouth against the real
        one and the viseme-lookup baseline's (``synthesized_``, ``viseme_lookup_`` and the figures of
        :func:`talkmesh.report.mouth_metrics.sequence_metrics`, the detector on both sides, the /p b m/ closures
        judged by its closed-lip threshold on the corpus), and the alignment's (``alignment_``,
        :func:`talkmesh.report.corpus_metrics.utterance_alignment_metrics`).
    """
    from talkmesh.io.records import read_npz
    from talkmesh.io.textgrid import read_frame_labels
    from talkmesh.io.video import VideoReader
    from talkmesh.mmm import morphable
    from talkmesh.mmm.paste import pasted_frames
    from talkmesh.report import real_speaker
    from talkmesh.report.corpus_metrics import utterance_alignment_metrics
    from talkmesh.report.mouth_metrics import to_analysis_pixels
    from talkmesh.tracking.point_sets import load_points

    video_fps = VideoReader(paths["video"]).fps
    detected = real_speaker.video_landmarks(paths["video"])
    examples = read_npz(paths["examples"], "prepare the example meshes again")
    speech_phones = read_frame_labels(paths["speech_labels"])
    phones = speech_phones[real_speaker.nearest_frames(len(speech_phones), speech_fps,
                                                       real_speaker.frame_times_s(len(detected), video_fps))]
    thresholds = json.loads(Path(paths["closure_thresholds"]).read_text(encoding="utf-8"))
    figures = real_speaker.speech_against_video(
        read_npz(paths["speech_weights"], "make the speech meshes again")["weights"], speech_fps, speech_phones,
        detected, video_fps, examples["vertices"], examples["handles"], int(examples["reference"]),
        read_npz(paths["corpus_weights"], "solve the corpus animation again")["weights"],
        read_frame_labels(paths["corpus_labels"]),
        read_npz(paths["drive_weights"], "solve the drive video again")["weights"], video_phones=phones,
        closure_threshold_px=thresholds["closure_threshold_px"])
    figures.update(real_speaker.tracking_against_landmarks(
        read_npz(paths["drive_track"], "track the drive video again")["points"], detected))
    model = morphable.load_model(paths["morphable"])
    motion = read_npz(paths["motion"], "estimate the head motion again")
    info = json.loads(Path(paths["info"]).read_text(encoding="utf-8"))
    box = np.asarray(motion["mouth_box"])
    reference = to_analysis_pixels(load_points(paths["points"]), info["source_size"], info["analysis_size"])
    template = next(iter(VideoReader(paths["stabilized"])))[2]
    real_crops, real_points = real_speaker.real_video_in_crop(paths["video"], template, motion["mask"], box, detected)
    for name, mouth_path in (("synthesized", paths["mouth"]), ("viseme_lookup", paths["baseline_mouth"])):
        crops = np.stack([frame for _, _, frame in VideoReader(mouth_path)])
        points = real_speaker.detected_crop_points(
            pasted_frames(mouth_path, paths["stabilized"], paths["motion"], paths["corpus_labels"]), box)
        mouth = real_speaker.mouth_against_video(model, crops, points, speech_fps, real_crops, real_points,
                                                 video_fps, reference - box[:2], phones, thresholds)
        figures.update({f"{name}_{key}": value for key, value in mouth.items() if key != "frames"})
    known = paths.get("known_timing")
    if known:
        figures.update(utterance_alignment_metrics(paths["alignment"], known if isinstance(known, str) else known[0]))
    write_json(out_path, figures)
    return figures


def metrics_real_closure_thresholds(stabilized_path, labels_path, motion_path, out_path):
    """Rule ``metrics_real_closure_thresholds``: the landmark detector's closed-lip threshold on a real speaker's
    corpus (:func:`talkmesh.report.real_speaker.detected_closure_thresholds`), which judges his test sentences'
    closures, real and synthesized."""
    from talkmesh.io.records import read_npz
    from talkmesh.report import real_speaker

    box = np.asarray(read_npz(motion_path, "estimate the head motion again", keys=("mouth_box",))["mouth_box"])
    figures = real_speaker.detected_closure_thresholds(stabilized_path, labels_path, box)
    write_json(out_path, figures)
    return figures


def metrics_real_speaker(sentence_paths, closure_thresholds_path, out_path):
    """Rule ``metrics_real_speaker``: the test sentences' figures (:func:`metrics_real_sentence`) summarized by
    :func:`talkmesh.report.real_speaker.summarize`, with each sentence's own figures under ``per_sentence`` and the
    closed-lip threshold they were judged by (:func:`metrics_real_closure_thresholds`) as ``detector_*``."""
    from talkmesh.report import real_speaker

    per_sentence = {Path(path).parent.name: json.loads(Path(path).read_text()) for path in sentence_paths}
    thresholds = json.loads(Path(closure_thresholds_path).read_text(encoding="utf-8"))
    figures = (real_speaker.summarize(per_sentence)
               | {f"detector_{key}": value for key, value in thresholds.items()}
               | {"per_sentence": per_sentence})
    write_json(out_path, figures)
    return figures
