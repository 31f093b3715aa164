"""Lips that close for /p b m/: a closed-lip target learnt from the corpus, held where an utterance's closures are.

A regression from phones to the mouth (the phone window, the dominance model) gives each frame what the corpus did
there on average. A /p b m/ closure lasts two or three frames, and where in its aligned segment the lips meet varies
by a frame from one closure to the next, so that average is half closed. On GRID speaker s1's 20 validation takes
(positions 3 modulo 10 of his 250, in neither training nor test), the phone window's synthesized mouth closed at
16 of the 25 closures his lips made (the landmark detector on both, the corpus's closed-lip threshold); its
synthesized gaps at a closure were 3.2-4.8 px where his were 1.7-3.3. The paper's phoneme trajectories weight those
frames' targets instead (``closure_weight``, `talkmesh.mmm.trajectory`); this module is the regressions' way.

- **Target** (:func:`closed_lips`): in each training sentence's /p b m/ segment, widened by a frame either side, the
  frame whose tracked inner lips are closest together (the corpus's own track, the workflow's instrument); the mean
  of those frames' parameters. On GRID s1's 75 training segments that frame is the segment's first (26) or the one
  before it (35): the lips meet before the sound the aligner hears, and only in 15 later.
- **Hold** (:func:`hold_closures`): in an utterance, the frames around each /p b m/ segment's first frame where the
  corpus's lips meet take the target, the frame either side of those half of it. Where is learnt from the corpus
  (:func:`closure_span_s`: the middle half of the most closed frames' offsets): on GRID s1 from a frame before the
  segment's first to that frame; on the studio's seed 0, whose lips meet on the segment's first frame (24 of 48)
  or the next (19), from the first to the next.

On those validation takes the hold closes 25 of his 25 closures, the opening correlation 0.775 -> 0.779.

The speech path's model of the corpus animation's example weights can hold the closed lips the same way
(:class:`HoldingClosures`, from the target its file keeps: `with_held_closures`; ``hold_closed_lips`` of
``meshik.speech_trajectory``, off by default). It costs a regression its average error, for lips that visibly meet:
on the studio's seed 0 the dominance model's held-out lip error over the better baseline goes 0.541 -> 0.659 with it
(its corpus test sentences 0.350 -> 0.376; the studio's speaker closes by the same dominance functions), and on GRID
s1 the phone window's corpus test sentences 0.658 -> 0.664.
"""
import dataclasses

import numpy as np

from talkmesh.mmm.phones import normalized, phone_class, segments


def bilabial_segments(labels):
    """Half-open frame ranges ``(start, stop)`` of the /p b m/ segments of a per-frame phone sequence (T,) str."""
    return [(start, stop) for label, start, stop in segments([normalized(label) for label in labels])
            if phone_class(label) == "bilabial"]


def closed_lips(parameters, labels, spans, gap):
    """The closed-lip target of a corpus: the mean parameters of each training /p b m/ segment's most closed frame.

    Parameters
    ----------
    parameters : (T, d) float
        The corpus frames' parameters (MMM ``[alpha, beta]``).
    labels : (T,) str
        The frame phones.
    spans : list of (start, stop)
        The training sentences.
    gap : (T,) float
        Each corpus frame's inner-lip gap (tracked points, :func:`talkmesh.core.features.inner_gap_px`).

    Returns
    -------
    target : (d,) float64 or None
        None when no training sentence has a /p b m/.
    offsets : (n,) int64
        For each segment, its most closed frame's offset from the segment's first frame.
    """
    parameters, gap = np.asarray(parameters, np.float64), np.asarray(gap, np.float64)
    if len(gap) != len(parameters):
        raise ValueError(f"{len(gap)} inner-lip gaps for {len(parameters)} corpus frames")
    picked, offsets = [], []
    for a, b in spans:
        for start, stop in bilabial_segments(labels[a:b]):
            lo, hi = a + max(start - 1, 0), a + min(stop + 1, b - a)
            if not np.isfinite(gap[lo:hi]).any():
                continue
            frame = lo + int(np.nanargmin(gap[lo:hi]))
            picked.append(frame)
            offsets.append(frame - a - start)
    if not picked:
        return None, np.zeros(0, np.int64)
    return parameters[picked].mean(axis=0), np.asarray(offsets, np.int64)


def closure_span_s(offsets, fps):
    """Where an utterance holds the closed lips, from the corpus's most closed frames' ``offsets`` (n,) int (frames
    from their segment's first, :func:`closed_lips`) at ``fps``: ``(from_s, to_s)`` float, the 25th and 75th
    percentiles of the offsets in seconds."""
    low, high = np.percentile(np.asarray(offsets, np.float64), [25, 75])
    return float(np.round(low) / fps), float(np.round(high) / fps)


def file_span_s(arrays):
    """The hold's ``(from_s, to_s)`` kept in a speech model file's arrays (``closure_span_s``); a file written before
    the span was learnt keeps ``closure_lead_s``, held from that long before the segment's first frame to it."""
    if "closure_span_s" in arrays:
        return tuple(float(value) for value in arrays["closure_span_s"])
    return -float(arrays["closure_lead_s"]), 0.0


def hold_weights(labels, fps, span_s):
    """(T,) float64 in [0, 1]: how much of the closed-lip target each frame of an utterance takes.

    1 from ``span_s[0]`` to ``span_s[1]`` seconds after each /p b m/ segment's first frame (each rounded towards
    the segment's first frame to whole frames), 0.5 on the frame either side of those, 0 elsewhere; ``labels``
    (T,) str at ``fps`` frames per second.
    """
    def frames(seconds):
        return int(np.sign(seconds) * np.floor(abs(seconds) * fps + 1e-9))

    weights = np.zeros(len(labels))
    for start, _ in bilabial_segments(labels):
        first, last = max(start + frames(span_s[0]), 0), min(start + frames(span_s[1]), len(weights) - 1)
        weights[first:last + 1] = 1.0
        for edge in (first - 1, last + 1):
            if 0 <= edge < len(weights):
                weights[edge] = max(weights[edge], 0.5)
    return weights


def hold_closures(parameters, labels, fps, target, span_s):
    """An utterance's synthesized parameters (T, d) with the closed-lip target (d,) blended in by
    :func:`hold_weights` over ``span_s``; returns (T, d) float64."""
    parameters = np.asarray(parameters, np.float64)
    weights = hold_weights(labels, fps, span_s)[:, None]
    return parameters + weights * (np.asarray(target, np.float64) - parameters)


@dataclasses.dataclass
class HoldingClosures:
    """A regression (phone window, dominance model, corrected or not) whose every prediction holds the corpus's
    closed lips.

    Attributes
    ----------
    model : talkmesh.mmm.phone_window.PhoneWindowModel, talkmesh.mmm.dominance.DominanceModel or CorrectedDominance
    target : (d,) float64
        The closed-lip target (:func:`closed_lips`).
    span_s : (float, float)
        Where around each /p b m/ segment's first frame the target is held (:func:`hold_weights`).
    """

    model: object
    target: np.ndarray
    span_s: tuple

    @property
    def dimensions(self):
        return self.model.dimensions

    @property
    def fps(self):
        return self.model.fps

    @property
    def reads_audio(self):
        return getattr(self.model, "reads_audio", False)

    def predict(self, labels, fps=None, audio=None):
        """The model's prediction (T, d) for frame phones (T,) str at ``fps`` (default the corpus's), with the
        target held at the closures (:func:`hold_closures`)."""
        fps = self.model.fps if fps is None else fps
        return hold_closures(self.model.predict(labels, fps, audio), labels, fps, self.target, self.span_s)


def with_held_closures(model, arrays):
    """``model`` holding the closed-lip target of its speech model file's ``arrays`` (``closure_target`` (d,), and
    :func:`file_span_s`) as :class:`HoldingClosures`; the model itself when the file has none."""
    if "closure_target" not in arrays:
        return model
    return HoldingClosures(model, np.asarray(arrays["closure_target"], np.float64), file_span_s(arrays))
