"""The speech path end to end: build the MMM from the corpus, analyze it, learn the phoneme trajectories,
and synthesize the mouth video of new speech. Each function is one workflow rule's work."""
import numpy as np

from talkmesh import mmm, trajectory
from talkmesh.corpus import read_frame_labels
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.video import VideoReader, VideoWriter


def build(mouth_path, flow_paths, labels_path, motion_path, out_path, n_prototypes=46):
    """Prototypes and PCA from the corpus's training sentences (three of every five; see corpus_split)."""
    masks, _ = trajectory.corpus_split(read_frame_labels(labels_path))
    with np.load(motion_path) as motion:
        box = motion["mouth_box"]
    model = mmm.build_model(mouth_path, list(flow_paths), n_prototypes=n_prototypes, train_frames=masks["train"],
                            mouth_box=box)
    model.save(out_path)


def analyze_chunk(model_path, mouth_path, flow_paths, chunk, chunks, out_path, prior=1.0, iterations=2):
    """The shape and texture parameters of one chunk of corpus frames, and how well they reproduce them."""
    model = mmm.load_model(model_path)
    count = VideoReader(mouth_path).frame_count
    start, stop = count * chunk // chunks, count * (chunk + 1) // chunks
    result = mmm.analyze_frames(model, mouth_path, list(flow_paths), start, stop, prior=prior, iterations=iterations)
    write_npz(out_path, {"frames": result.frames, "parameters": result.parameters, "psnr_db": result.psnr_db})


def read_analysis(chunk_paths):
    """All corpus frames' parameters (T, d) and PSNR (T,), in frame order."""
    parts = [read_npz(path, "rerun the mmm_analyze rule: snakemake --forcerun mmm_analyze") for path in chunk_paths]
    order = np.argsort(np.concatenate([part["frames"] for part in parts]))
    parameters = np.concatenate([part["parameters"] for part in parts])[order]
    psnr = np.concatenate([part["psnr_db"] for part in parts])[order]
    return parameters, psnr


def train(analysis_paths, labels_path, out_path):
    """Phoneme models from the training sentences, trained on the tuning ones; measured on the test ones.

    Returns
    -------
    dict
        Flat figures for the mmm metrics: analysis PSNR on test frames, trajectory error before and after
        training, the trained smoothness.
    """
    labels = read_frame_labels(labels_path)
    parameters, psnr = read_analysis(analysis_paths)
    masks, sets = trajectory.corpus_split(labels)
    models = trajectory.fit_phoneme_models(parameters[masks["train"]], labels[masks["train"]])

    def pairs(spans):
        return [(labels[a:b], parameters[a:b]) for a, b in spans]

    trained, report = trajectory.train(models, pairs(sets["tune"]), validation=pairs(sets["test"]))
    write_npz(out_path, trained.to_arrays())
    count = sum(b - a for a, b in sets["test"]) * models.dimensions
    figures = {"analysis_psnr_test_mean_db": float(psnr[masks["test"]].mean()),
               "analysis_psnr_test_p5_db": float(np.percentile(psnr[masks["test"]], 5)),
               "trained_smoothness": float(trained.smoothness), "test_frames": int(masks["test"].sum())}
    for name, candidate in (("untrained", models), ("trained", trained)):
        loss = trajectory.trajectory_loss(candidate, pairs(sets["test"]), with_gradient=False)[0]
        figures[f"trajectory_test_nrmse_{name}"] = float(np.sqrt(loss / count))
    return figures


def synthesize_mouth(morphable_path, phonemes_path, labels_path, fps, out_path):
    """The mouth video of an utterance from its frame phones: trajectory, then MMM synthesis (lossless)."""
    model = mmm.load_model(morphable_path)
    with np.load(phonemes_path) as arrays:
        phonemes = trajectory.PhonemeModels.from_arrays(arrays, source=str(phonemes_path))
    labels = read_frame_labels(labels_path)
    parameters = trajectory.synthesize_trajectory(phonemes, labels)
    with VideoWriter(out_path, fps, model.size, lossless=True) as writer:
        for image in mmm.synthesize_sequence(model, parameters):
            writer.write(mmm.to_uint8_image(image))
    return parameters


def background_frames(labels, frame_count, min_run=15):
    """Corpus frames to put a new mouth into: the longest silent stretch, played forward and back.

    In silence the corpus speaker's jaw and chin are still, so nothing outside the pasted mouth speaks;
    the eyes keep their natural blinks and motion.

    Returns
    -------
    (frame_count,) int64
        Corpus frame indices.
    """
    runs = [(stop - start, start, stop) for label, start, stop in trajectory.segments(np.asarray(labels))
            if label == trajectory.SILENCE and stop - start >= min_run]
    _, start, stop = max(runs) if runs else (0, 0, len(labels))
    span = np.arange(start, stop)
    cycle = np.concatenate([span, span[-2:0:-1]]) if len(span) > 2 else span
    return cycle[np.arange(frame_count) % len(cycle)]


def paste_face(mouth_path, stabilized_path, motion_path, corpus_labels_path, audio_path, fps, out_path,
               feather_px=4.0):
    """The synthesized mouth pasted onto the stabilized corpus head, colours matched, with the utterance's
    audio: ``face.mp4`` (H.264 + AAC) at the analysis size."""
    import tempfile
    from pathlib import Path

    from talkmesh.io.video import mux_audio, read_frames
    from talkmesh.progress import Progress

    with np.load(motion_path) as motion:
        box = motion["mouth_box"]
    mouths = VideoReader(mouth_path)
    picks = background_frames(read_frame_labels(corpus_labels_path), mouths.frame_count)
    backgrounds = dict(zip(np.unique(picks).tolist(), read_frames(stabilized_path, np.unique(picks))))
    x0, y0, x1, y1 = (int(v) for v in box)
    mask = mmm.mouth_mask((x1 - x0, y1 - y0))
    progress = Progress(f"paste {Path(out_path).parent.name}", mouths.frame_count)
    with tempfile.TemporaryDirectory(dir=Path(out_path).parent) as scratch:
        picture = Path(scratch) / "picture.mp4"
        with VideoWriter(picture, fps, VideoReader(stabilized_path).size) as writer:
            for (index, _, crop), pick in zip(mouths, picks):
                frame = backgrounds[int(pick)]
                region = frame[y0:y1, x0:x1].astype(np.float32)
                ring = ~mask  # the box outside the ellipse: skin the crop must blend into
                shift = region[ring].mean(axis=0) - crop[ring].astype(np.float32).mean(axis=0)
                matched = np.clip(crop.astype(np.float32) + shift, 0, 255).astype(np.uint8)
                writer.write(mmm.paste_mouth(frame, matched, box, feather_px=feather_px, mask=mask))
                progress.update()
        progress.close()
        mux_audio(picture, audio_path, out_path)
