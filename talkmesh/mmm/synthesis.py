"""The speech path end to end: build the MMM from the corpus, analyze it, learn the phoneme trajectories,
and synthesize the mouth video of new speech. Each function is one workflow rule's work."""
import dataclasses
import logging

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.features import inner_gap_px
from talkmesh.core.settings import TrajectorySettings
from talkmesh.corpus.digitize import read_clip_starts, read_frame_labels
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.video import VideoReader, VideoWriter
from talkmesh.io.textgrid import read_frame_rate
from talkmesh.mmm import (
    analysis, audio_features, closures, dominance, morphable, phone_window, phones, trajectory, warp)

log = logging.getLogger("talkmesh")


def build(mouth_path, flow_paths, labels_path, motion_path, out_path, n_prototypes=46):
    """Prototypes and PCA from the corpus's training sentences (three of every five; see corpus_split)."""
    masks, _ = phones.corpus_split(read_frame_labels(labels_path), read_clip_starts(labels_path))
    with np.load(motion_path) as motion:
        box = motion["mouth_box"]
    model = morphable.build_model(mouth_path, list(flow_paths), n_prototypes=n_prototypes, train_frames=masks["train"],
                            mouth_box=box)
    model.save(out_path)


def analyze_chunk(model_path, mouth_path, flow_paths, chunk, chunks, out_path, prior=1.0, iterations=2):
    """The shape and texture parameters of one chunk of corpus frames, and how well they reproduce them."""
    model = morphable.load_model(model_path)
    count = VideoReader(mouth_path).frame_count
    start, stop = count * chunk // chunks, count * (chunk + 1) // chunks
    result = analysis.analyze_frames(model, mouth_path, list(flow_paths), start, stop, prior=prior, iterations=iterations)
    write_npz(out_path, {"frames": result.frames, "parameters": result.parameters, "psnr_db": result.psnr_db})


def read_analysis(chunk_paths):
    """All corpus frames' parameters (T, d) and PSNR (T,), in frame order."""
    parts = [read_npz(path, "rebuild this analysis chunk") for path in chunk_paths]
    order = np.argsort(np.concatenate([part["frames"] for part in parts]))
    parameters = np.concatenate([part["parameters"] for part in parts])[order]
    psnr = np.concatenate([part["psnr_db"] for part in parts])[order]
    return parameters, psnr


def train(analysis_paths, labels_path, out_path, settings=None, audio_path=None, track_path=None):
    """Phoneme models from the training sentences, trained on the tuning ones; measured on the test ones.

    Parameters
    ----------
    settings : talkmesh.core.settings.TrajectorySettings, optional
        The ``mmm.trajectory`` settings (the defaults when None): smoothness ``order``,
        the ``core_fraction`` of each phone segment the targets come from, the class's weight ``prior_frames``
        in each phone's statistics, the ``closure_weight`` of /p b m/ frames, ``per_dimension_smoothness``,
        ``train_variances`` (``hold_closure_variances``: the /p b m/ ones only tighten), L-BFGS ``iterations``,
        ``variance_pull``, and ``means_pull``: if not null, the phone targets are refitted through the trained
        smoother on the training sentences (`talkmesh.mmm.trajectory.fit_means`, this ridge weight in frames),
        then ``lam`` and the variances are trained again for them (see `talkmesh.mmm.trajectory`); ``model``,
        what the mouth is synthesized with (``phonemes``, ``phone_window`` with its ``window_s``, ``dominance``, a
        list of them or ``auto``; see :func:`train_speech_model`); ``audio_window_s``, how far either side of each
        frame the phone window reads the audio's energies (null: the phones alone).
    audio_path : str or Path, optional
        The corpus audio (``results/corpus/audio.wav``), for a phone window that reads it.
    track_path : str or Path, optional
        The corpus's tracked points (``results/corpus/track.npz``): their inner-lip gap finds the closed-lip target
        a phone window or dominance model holds at an utterance's /p b m/ (`talkmesh.mmm.closures`).

    Returns
    -------
    dict
        Flat figures for the mmm metrics: analysis PSNR on test frames, trajectory error before and after
        training, the trained smoothness.
    """
    labels, starts = read_frame_labels(labels_path), read_clip_starts(labels_path)
    parameters, psnr = read_analysis(analysis_paths)
    masks, _ = phones.corpus_split(labels, starts)
    fps = read_frame_rate(labels_path)
    arrays, figures = train_speech_model(parameters, labels, settings, clip_starts=starts, fps=fps,
                                         audio=corpus_audio_features(audio_path, settings, len(labels), fps, starts),
                                         gap=corpus_gap(track_path, len(labels)))
    write_npz(out_path, arrays)
    return {"analysis_psnr_test_mean_db": float(psnr[masks["test"]].mean()),
            "analysis_psnr_test_p5_db": float(np.percentile(psnr[masks["test"]], 5)), **figures}


def phoneme_models(parameters, labels, settings):
    """The untrained phoneme models of (T, d) ``parameters`` and (T,) ``labels`` with the ``mmm.trajectory``
    ``settings``' smoothness order, phone cores, class prior and /p b m/ weight."""
    models = trajectory.fit_phoneme_models(parameters, labels, order=settings.order,
                                           core_fraction=settings.core_fraction, prior_frames=settings.prior_frames)
    return dataclasses.replace(models, closure_weight=float(settings.closure_weight))


def training_options(settings):
    """`talkmesh.mmm.trajectory.train`'s keyword arguments from the ``mmm.trajectory`` settings."""
    return {"iterations": settings.iterations, "variance_pull": settings.variance_pull,
            "train_variances": settings.train_variances, "hold_closure_variances": settings.hold_closure_variances,
            "per_dimension": settings.per_dimension_smoothness}


def train_trajectories(parameters, labels, settings=None, shared_scale=False, clip_starts=None):
    """The trained phoneme models of a corpus's per-frame parameters (the MMM's, or MeshIK's example weights).

    Parameters
    ----------
    parameters : (T, d) float64
        One row per corpus frame.
    labels : (T,) str
        The frame phones.
    settings : talkmesh.core.settings.TrajectorySettings, optional
        As for :func:`train`.
    shared_scale : bool
        Measure the trajectory error of all dimensions in one unit (the RMS of their standard deviations)
        instead of each in its own: for commensurable parameters such as example weights, some of which the
        corpus barely moves.
    clip_starts : (k,) int, optional
        First frame of each take of a corpus of many: no sentence spans two (`talkmesh.mmm.phones.corpus_split`).

    Returns
    -------
    (trajectory.PhonemeModels, dict)
        The trained models, and figures: the test sentences' trajectory error before and after training
        (normalized RMS), the trained smoothness's median, the test frame count.
    """
    settings = settings or TrajectorySettings()
    masks, sets = phones.corpus_split(labels, clip_starts)
    models = phoneme_models(parameters[masks["train"]], labels[masks["train"]], settings)
    if shared_scale:
        models = dataclasses.replace(models, scale=np.full(models.dimensions, np.sqrt(np.mean(models.scale ** 2))))

    def pairs(spans):
        return [(labels[a:b], parameters[a:b]) for a, b in spans]

    def fit(start):
        return trajectory.train(start, pairs(sets["tune"]), validation=pairs(sets["test"]),
                                **training_options(settings))

    untrained = models  # the sample means at the starting smoothness, for the figures
    trained, report = fit(models)
    if settings.means_pull is not None:
        # targets through the smoother, fitted on the sentences the sample means came from; then the smoothness
        # and variances again, from their sample values, for the new targets
        refit = trajectory.fit_means(trained, pairs(sets["train"]), pull=float(settings.means_pull))
        models = dataclasses.replace(models, means=refit.means, sample_means=refit.sample_means)
        trained, report = fit(models)
    count = sum(b - a for a, b in sets["test"]) * models.dimensions
    figures = {"trained_smoothness_median": report["smoothness_median"], "test_frames": int(masks["test"].sum())}
    for name, candidate in (("untrained", untrained), ("trained", trained)):
        loss = trajectory.trajectory_loss(candidate, pairs(sets["test"]), with_gradient=False)[0]
        figures[f"trajectory_test_nrmse_{name}"] = float(np.sqrt(loss / count))
    return trained, figures


def train_speech_model(parameters, labels, settings=None, shared_scale=False, clip_starts=None, fps=None,
                       projection=None, audio=None, gap=None):
    """The arrays of a speech model file: the trained phoneme models (:func:`train_trajectories`), and the other
    models ``settings.model`` asks for (`talkmesh.mmm.phone_window.candidates`): the phone window, fitted on the same
    training sentences (its ridge chosen on the tuning ones, `talkmesh.mmm.phone_window`), the dominance model
    (`talkmesh.mmm.dominance`), fitted on both, and that dominance model corrected by a phone window of what it
    leaves (`talkmesh.mmm.phone_window.fit_correction`). Of several, the one nearest the corpus's own test sentences is
    kept (`talkmesh.mmm.phone_window.sentence_error`); the file's ``model`` says which synthesizes. With
    ``settings.remove_take_means``, a corpus of many takes is first brought to one mean (:func:`without_take_means`),
    and so are the errors' targets.

    Measured when it was made (corpus test sentences, errors in the choice's units): on GRID speaker s1 the phone
    window wins over the phoneme trajectories, for the example weights (0.59 against 0.70; the meshes' inner-lip
    gap against the landmark detector on his video correlates 0.81 against 0.74) and the MMM parameters (0.53
    against 0.65); on the studio's seed 0 the phoneme trajectories win both (0.45 against 0.54, 0.77 against
    0.83): its speaker is animated by phone targets and a smoothing, the trajectory model's own form. Over the
    corpus animation, the dominance model wins on every studio corpus (seed 0: 0.350 against the phonemes' 0.424)
    and the phone window stays ahead on GRID s1 (0.687 against 0.699); the corrected dominance model is nearer
    still on the studio (seeds 0, 2 and 4 at 90 s: 0.278, 0.277, 0.282 against the dominance model's 0.292, 0.288,
    0.294). Over the MMM parameters, offered all four, every studio corpus at 90 s keeps the corrected dominance
    model (seed 0: 0.744 against the phonemes' 0.767, the dominance model's 0.747, the phone window's 0.815), and
    so does GRID s1's, by a hair (0.733 against the phone window's 0.734).

    Parameters
    ----------
    parameters : (T, d) float64
    labels : (T,) str
    settings : talkmesh.core.settings.TrajectorySettings, optional
    shared_scale, clip_starts
        As for :func:`train_trajectories`.
    fps : float, optional
        The corpus's frame rate (needed for any model but ``phonemes``).
    projection : (d, q) float, optional
        What the errors are measured on (`talkmesh.mmm.phone_window.fit_phone_window`).
    audio : (T, b) float, optional
        The corpus frames' audio features (:func:`corpus_audio_features`): the phone window reads them too.
    gap : (T,) float, optional
        The corpus frames' tracked inner-lip gap: with it, when a regression (phone window, dominance) is kept and
        ``settings.hold_closed_lips``, the file also holds the closed-lip target it synthesizes with
        (`talkmesh.mmm.closures`) as ``closure_target`` (d,), and where around each /p b m/ segment's first frame it
        is held as ``closure_span_s`` (2,) (seconds, `talkmesh.mmm.closures.closure_span_s`).

    Returns
    -------
    arrays : dict of str to array
        For :func:`talkmesh.mmm.phone_window.read_speech_model`.
    figures : dict
        Those of :func:`train_trajectories`; with other models also ``test_error_<model>`` for each model trained
        (the choice's units) and ``<model>_chosen`` (1 or 0) for each but the phonemes, ``test_error_held_closures``
        where the closed lips are held (the kept model's error with them); with a phone window
        ``trajectory_test_nrmse_phone_window`` (in the trajectories' units) and ``phone_window_ridge``.
    """
    settings = settings or TrajectorySettings()
    names = phone_window.candidates(settings.model)
    if settings.remove_take_means:
        parameters = without_take_means(parameters, clip_starts)
    trained, figures = train_trajectories(parameters, labels, settings, shared_scale, clip_starts)
    arrays = trained.to_arrays() | {"model": np.array("phonemes")}
    if names == ("phonemes",):
        return arrays, figures
    if not fps:
        raise InputError("the corpus frame phones", "give no frame rate (one frame or none)",
                         "digitize a corpus of more than one frame")
    labels = np.asarray(labels)
    _, sets = phones.corpus_split(labels, clip_starts)
    models = {"phonemes": trained}
    if "phone_window" in names:
        window, report = phone_window.fit_phone_window(parameters, labels, sets["train"], fps, settings.window_s,
                                                       tune_spans=sets["tune"], projection=projection, audio=audio,
                                                       audio_window_s=settings.audio_window_s)
        squared = sum(float(np.sum(((window.predict(labels[a:b], audio=phone_window.audio_rows(audio, a, b))
                                     - parameters[a:b]) / trained.scale) ** 2)) for a, b in sets["test"])
        count = sum(b - a for a, b in sets["test"]) * parameters.shape[1]
        figures |= {"trajectory_test_nrmse_phone_window": float(np.sqrt(squared / count)),
                    "phone_window_ridge": report["ridge"]}
        models["phone_window"] = window
    takes = phones.take_spans(len(labels), clip_starts)
    if "dominance" in names:
        # it has nothing to tune, so it learns from the tuning sentences too (studio seeds 1, 2, 4 and 5 at 45 s,
        # corpus test sentences: 0.458, 0.329, 0.387, 0.360 -> 0.372, 0.317, 0.385, 0.372)
        models["dominance"], _ = dominance.fit_dominance(parameters, labels, sets["train"] + sets["tune"], fps,
                                                         projection, takes)
    if "dominance_window" in names:
        models["dominance_window"] = phone_window.fit_correction(models["dominance"], parameters, labels, sets, fps,
                                                                projection, audio, settings.audio_window_s, takes)
    # each test sentence synthesized from silence to silence, as an utterance is
    errors = {name: phone_window.sentence_error(model, parameters, labels, sets["test"], sets["train"], projection,
                                                audio, takes)
              for name, model in models.items()}
    chosen = min(names, key=errors.get)
    log.info("speech model: " + ", ".join(f"{name} {error:.4f}" for name, error in errors.items())
             + f" on the corpus's test sentences; {chosen} kept")
    if chosen != "phonemes":
        arrays |= models[chosen].to_arrays() | {"model": np.array(chosen)}
    if gap is not None and chosen != "phonemes" and settings.hold_closed_lips:  # a regression: the corpus's closed lips
        target, offsets = closures.closed_lips(parameters, labels, sets["train"], gap)
        if target is not None:
            span = closures.closure_span_s(offsets, fps)
            held = phone_window.sentence_error(closures.HoldingClosures(models[chosen], target, span), parameters,
                                               labels, sets["test"], sets["train"], projection, audio, takes)
            log.info(f"closed lips held: {held:.4f} on the corpus's test sentences, {errors[chosen]:.4f} without")
            arrays |= {"closure_target": target, "closure_span_s": np.array(span)}
            figures |= {"closure_segments": len(offsets), "test_error_held_closures": held,
                        "closure_before_segment_fraction": float(np.mean(offsets < 0))}
    return arrays, figures | {f"test_error_{name}": error for name, error in errors.items()} \
        | {f"{name}_chosen": float(chosen == name) for name in models if name != "phonemes"}


def corpus_gap(track_path, frame_count):
    """The inner-lip gap (T,) float64 of the corpus's tracked points (``results/corpus/track.npz``), or None without
    a track; a track of another length than the corpus's ``frame_count`` frames is stale (InputError naming it)."""
    if track_path is None:
        return None
    points = read_npz(track_path, "track the corpus again", keys=("points",))["points"]
    if len(points) != frame_count:
        raise InputError(track_path, f"holds {len(points)} frames, the corpus {frame_count}",
                         "track the corpus again from the current corpus", stale=track_path)
    return inner_gap_px(points)


def corpus_audio_features(audio_path, settings, frame_count, fps, clip_starts=None):
    """The corpus frames' audio features (`talkmesh.mmm.audio_features.speech_features`, each take normalized on its
    own) when the settings' phone window reads audio, else None. (T, b) float64"""
    if (audio_path is None or settings is None or settings.audio_window_s is None
            or not set(phone_window.AUDIO_READERS) & set(phone_window.candidates(settings.model))):
        return None
    return audio_features.speech_features(audio_path, frame_count, fps, clip_starts)


def without_take_means(parameters, clip_starts=None):
    """Each take of a corpus of many brought to the corpus's mean: its own mean taken away, the whole corpus's added.

    What differs from take to take as a whole (another day's light, the head's place after registration) is
    nothing the phones say; in GRID speaker s1's 49 takes it is 78 % of the MMM shape parameters' variance and
    89 % of the texture's. A corpus of one take is returned as it is.

    Parameters
    ----------
    parameters : (T, d) float
    clip_starts : (k,) int, optional
        First frame of each take.

    Returns
    -------
    (T, d) float64
    """
    parameters = np.asarray(parameters, np.float64)
    takes = phones.take_spans(len(parameters), clip_starts)
    if len(takes) < 2:
        return parameters
    out = parameters.copy()
    for start, stop in takes:
        out[start:stop] += parameters.mean(axis=0) - parameters[start:stop].mean(axis=0)
    return out


SYNTHESIS_METHODS = ("trajectory", "viseme_lookup")


def synthesize_mouth(morphable_path, phonemes_path, labels_path, fps, out_path, parameters_path=None,
                     method="trajectory", audio_path=None, articulation=1.0):
    """The mouth video of an utterance from its frame phones: trajectory, then MMM synthesis (lossless).

    Parameters
    ----------
    method : {"trajectory", "viseme_lookup"}
        The trained speech model (the file's ``model``: phoneme trajectories, phone window or dominance; the last two
        with the corpus's closed lips held at each /p b m/, `talkmesh.mmm.closures`), or the baseline: each phone's
        nearest prototype, held (no trajectory).
    parameters_path : str or Path, optional
        Where to write the MMM parameters of every frame (npz: ``parameters (T, Ks + Kt)``, ``method``).
    audio_path : str or Path, optional
        The utterance's audio, which a phone window trained with ``audio_window_s`` reads.
    articulation : float
        The speech model's trajectory moved this many times as far from its mean (`articulated`), before the
        closed lips are held; 1 leaves it as predicted. The viseme lookup ignores it.

    Returns
    -------
    (T, Ks + Kt) float64

    Raises
    ------
    InputError
        If the utterance has no frames.
    """
    if method not in SYNTHESIS_METHODS:
        raise ValueError(f"unknown synthesis method {method!r}; use one of {SYNTHESIS_METHODS}")
    labels = utterance_labels(labels_path)
    model = morphable.load_model(morphable_path)
    arrays = read_npz(phonemes_path, "retrain the phoneme models")
    if method == "trajectory":
        speech_model = phone_window.read_speech_model(arrays, phonemes_path)
        parameters = articulated(speech_model.predict(labels, fps, audio_features.for_model(
            speech_model, audio_path, len(labels), fps, phonemes_path)), articulation)
        if "closure_target" in arrays:
            parameters = closures.hold_closures(parameters, labels, fps, arrays["closure_target"],
                                                closures.file_span_s(arrays))
    else:
        phonemes = trajectory.PhonemeModels.from_arrays(arrays, source=str(phonemes_path))
        parameters = trajectory.viseme_lookup(phonemes, model.prototype_parameters(), labels)
    with VideoWriter(out_path, fps, model.size, lossless=True) as writer:
        for image in warp.synthesize_sequence(model, parameters, task=f"mmm synthesis ({method})"):
            writer.write(morphable.to_uint8_image(image))
    if parameters_path is not None:
        write_npz(parameters_path, {"parameters": parameters, "method": np.array(method)})
    return parameters


def articulated(parameters, gain):
    """A trajectory with every frame ``gain`` times as far from the trajectory's mean over the utterance.

    A regression from phones gives each frame the corpus's average there and so under-articulates: on GRID
    speaker s1 the phone window's MMM parameters spread a third as far as his analysed frames (RMS over the
    dimensions). Parameters (T, d) float; returns (T, d) float64.
    """
    parameters = np.asarray(parameters, np.float64)
    mean = parameters.mean(axis=0)
    return mean + gain * (parameters - mean)


def utterance_labels(labels_path):
    """An utterance's frame phones (T,) str; an utterance shorter than a frame is an input error."""
    labels = read_frame_labels(labels_path)
    if len(labels) == 0:
        raise InputError(labels_path, "has zero length: the utterance gives no video frame to animate",
                         "give speech at least one video frame long (34 ms at 29.97 fps)")
    return labels


def train_weights(weights_path, labels_path, out_path, settings=None, examples_path=None, audio_path=None,
                  track_path=None):
    """Phoneme models over MeshIK's example weights: the trajectory model of :func:`train`, trained on the
    corpus video's own animation (its frames tracked and solved like a drive video's) instead of its MMM
    parameters, so that speech can be animated without passing through a synthesized video.

    Parameters
    ----------
    weights_path : str or Path
        npz with ``weights (T, k)``: the example weights of every corpus frame.
    labels_path : str or Path
        The corpus frame phones (T rows).
    settings : talkmesh.core.settings.TrajectorySettings, optional
        As for :func:`train` (the ``mmm.trajectory`` settings with the ``meshik.speech_trajectory`` overrides).
    examples_path : str or Path, optional
        The prepared examples (``results/meshik/examples.npz``): the phone-window model's ridge is then chosen
        by the error of the feature vertices the weights move, not of the weights themselves (many examples
        move nothing the measures see).
    audio_path : str or Path, optional
        The corpus audio, as for :func:`train`.
    track_path : str or Path, optional
        The corpus's tracked points, as for :func:`train`: a regression kept then holds the closed lips of the
        corpus animation (the weights of the frames where the tracked inner lips are closest, `talkmesh.mmm.closures`).

    Returns
    -------
    dict
        The figures of :func:`train_speech_model`.
    """
    weights = read_npz(weights_path, "solve the corpus animation again",
                       keys=("weights",))["weights"].astype(np.float64)
    labels = read_frame_labels(labels_path)
    if len(weights) != len(labels):
        raise InputError(weights_path, f"has {len(weights)} frames, the corpus phones {len(labels)} "
                                       f"({labels_path})",
                         "track and solve the corpus animation again from the current corpus", stale=weights_path)
    projection = None
    if examples_path is not None:
        examples = read_npz(examples_path, "prepare the example meshes again", keys=("vertices", "handles", "reference"))
        vertices = np.asarray(examples["vertices"], np.float64)[:, examples["handles"]]  # (k, 48, 3)
        projection = (vertices - vertices[int(examples["reference"])]).reshape(len(vertices), -1)
    starts, fps = read_clip_starts(labels_path), read_frame_rate(labels_path)
    arrays, figures = train_speech_model(weights, labels, settings, shared_scale=True, clip_starts=starts, fps=fps,
                                         projection=projection,
                                         audio=corpus_audio_features(audio_path, settings, len(labels), fps, starts),
                                         gap=corpus_gap(track_path, len(labels)))
    write_npz(out_path, arrays)
    return figures
