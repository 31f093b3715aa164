"""Dominance model of coarticulation (Cohen and Massaro 1993): phones pull the mouth towards their own targets.

Each phone segment ``i`` (phone ``p_i``, from ``s_i`` to ``e_i`` seconds) has a dominance over time that is flat
over its core (the middle ``core_fraction`` of it) and falls away from the core at ``decay_per_s``:

    D_i(t) = strength[p_i] * exp(-decay_per_s * max(|t - (s_i + e_i) / 2| - core_fraction * (e_i - s_i) / 2, 0))

and a frame's parameters are the dominance-weighted mean of the targets of the phones around it:

    y(t) = sum_i D_i(t) target[p_i] / sum_i D_i(t)

A strong phone (a /p b m/ closure, a rounded /w/) holds its shape against weak neighbours (/t d n k/, which take
the shape of what surrounds them); a short phone between strong ones barely shows. A window regression
(`talkmesh.mmm.phone_window`) is linear in the phones and so cannot give a phone a say that depends on its
neighbours' strengths; this model can, with one strength per phone and two shared numbers.

**Fit** (:func:`fit_dominance`): for given strengths, decay and core, ``y`` is linear in the targets, which are
then the least-squares solution over the training sentences; the strengths (log), decay (log) and core (logit)
are found around that solve by nonlinear least squares (variable projection), the error measured as the phone
window measures it (``projection``: for example weights, on the feature vertices they move). A phone the corpus
never shows takes a seen one (`talkmesh.mmm.phones.seen_columns`).

A corpus sentence is cut in the middle of the silences around it, but an utterance is spoken from silence to
silence, and a phone's core is the middle of all of it: the fit reads each sentence's first and last runs whole
(`talkmesh.mmm.phones.whole_runs`). Read cut short, a sentence's closing silence has its core too near the last
word, the fitted decay lets the last phone's shape linger, and on seed 2's held-out sentences the mouth stayed open
for 5-8 frames after speech (lip error up to 4.3 % of the face width there, against 0.2 % on the drive path).

Measured when it was made (the studio's cells, the corpus animation's example weights; held-out sentences' lip
vertex error over the better baseline, with the model each cell chose before, the phoneme trajectories, in
brackets): seeds 1-5 at 45 s 0.537 (0.762), 0.777 (0.935), 0.522 (0.764), 0.650 (0.813), 0.572 (0.788); seeds 1
and 4 at 90 s 0.565 (0.728), 0.645 (0.839); seed 0 at 90 s 0.541 (0.734). With the silences read cut short:
0.591, 0.834, 0.575, 0.702, 0.621, 0.608, 0.684, 0.579. On GRID speaker s1 (takes of one sentence each, so nothing is
cut) the phone window with the audio stays nearer his corpus's test takes (0.687 against 0.699).
"""
import dataclasses
import logging

import numpy as np
from scipy.optimize import least_squares

from talkmesh.core.errors import InputError
from talkmesh.mmm.phones import require_frames, seen_columns, segments, training_set, whole_runs

log = logging.getLogger("talkmesh")

STRENGTH_PULL = 0.01
"""Pull of the log strengths towards 0 (all phones alike), against the RMS error in units of the training spread."""


@dataclasses.dataclass
class DominanceModel:
    """Phone targets blended by their dominance over time.

    Attributes
    ----------
    phones : list of str
        The phones seen in the training sentences (``SIL`` included).
    counts : (p,) int64
        Training frames of each phone.
    strengths : (p,) float64
        Each phone's dominance over its core (positive; only their ratios matter).
    decay_per_s : float
        How fast dominance falls away from a phone's core, per second.
    core_fraction : float
        The share of each phone, about its middle, over which its dominance is flat.
    targets : (p, d) float64
        Each phone's parameters.
    fps : float
        The corpus's frame rate (what `predict` assumes when not told another).
    """

    phones: list
    counts: np.ndarray
    strengths: np.ndarray
    decay_per_s: float
    core_fraction: float
    targets: np.ndarray
    fps: float

    @property
    def dimensions(self):
        return int(self.targets.shape[1])

    def blend(self, labels, fps=None):
        """(T, p) float64: each frame's share of every phone's target (rows sum to 1). labels (T,) str."""
        fps = self.fps if fps is None else float(fps)
        return _blend(_timed(self.phone_runs(labels), fps), len(labels), fps, np.log(self.strengths),
                      self.decay_per_s, self.core_fraction, len(self.phones))

    def phone_runs(self, labels):
        """list of (column, start, stop): the label sequence's phone segments, in frames, by phone column."""
        columns = seen_columns(labels, self.phones, self.counts, self.__dict__.setdefault("_reported", set()))
        return [(int(columns[start]), start, stop) for _, start, stop in segments(columns)]

    def predict(self, labels, fps=None, audio=None):
        """The parameters of every frame of a label sequence at ``fps`` (default the corpus's). labels (T,) str;
        ``audio`` is ignored (the model reads phones only); returns (T, d) float64."""
        require_frames(labels)
        return self.blend(labels, fps) @ self.targets

    def to_arrays(self, prefix="dominance_"):
        """Arrays for an npz (beside the phoneme models), keys starting with ``prefix``."""
        return {f"{prefix}phones": np.asarray(self.phones, str), f"{prefix}counts": self.counts,
                f"{prefix}strengths": self.strengths, f"{prefix}decay_per_s": np.float64(self.decay_per_s),
                f"{prefix}core_fraction": np.float64(self.core_fraction), f"{prefix}targets": self.targets,
                f"{prefix}fps": np.float64(self.fps)}

    @classmethod
    def from_arrays(cls, arrays, prefix="dominance_", source="dominance model"):
        if f"{prefix}targets" not in arrays:
            raise InputError(source, "holds no dominance model", "train the speech model again", stale=source)
        return cls(phones=[str(p) for p in arrays[f"{prefix}phones"]], counts=np.asarray(arrays[f"{prefix}counts"]),
                   strengths=np.asarray(arrays[f"{prefix}strengths"], np.float64),
                   decay_per_s=float(arrays[f"{prefix}decay_per_s"]),
                   core_fraction=float(arrays[f"{prefix}core_fraction"]),
                   targets=np.asarray(arrays[f"{prefix}targets"], np.float64), fps=float(arrays[f"{prefix}fps"]))


REACH_S = 3.0
"""A phone further than this from a block of frames is left out of their blend: at the decays fitted (18-30/s) its
dominance there is below e^-54 of its own, so a long utterance costs memory in proportion to its length, not its
square."""

BLOCK_FRAMES = 1000


def _timed(runs, fps):
    """A list of (column, start, stop) phone runs in frames as arrays: columns (s,) int, starts and stops (s,) in
    seconds."""
    columns, starts, stops = (np.array(values) for values in zip(*runs))
    return columns, starts / fps, stops / fps


def _blend(timed, frames, fps, log_strengths, decay_per_s, core_fraction, phone_count):
    """(frames, phone_count): the dominance-normalized share of each phone column at each frame's middle, of the
    phone runs ``timed`` (:func:`_timed`)."""
    columns, starts, stops = timed
    times = (np.arange(frames) + 0.5) / fps
    centres, halves = 0.5 * (starts + stops), 0.5 * core_fraction * (stops - starts)
    shares = np.zeros((phone_count, frames))
    for first in range(0, frames, BLOCK_FRAMES):
        block = times[first:first + BLOCK_FRAMES]
        near = np.flatnonzero((starts < block[-1] + REACH_S) & (stops > block[0] - REACH_S))
        distance = np.maximum(np.abs(block[:, None] - centres[None, near]) - halves[None, near], 0.0)
        dominance = np.exp(log_strengths[columns[near]][None, :] - decay_per_s * distance)  # (block, near)
        dominance /= dominance.sum(axis=1, keepdims=True)
        np.add.at(shares[:, first:first + len(block)], columns[near], dominance.T)
    return shares.T


def fit_dominance(parameters, labels, spans, fps, projection=None, takes=None, iterations=60):
    """A dominance model of a corpus's per-frame parameters (module docstring).

    Parameters
    ----------
    parameters : (T, d) float
        One row per corpus frame.
    labels : (T,) str
        The frame phones.
    spans : list of (start, stop)
        The training sentences (each sentence's phones pull only within it).
    fps : float
        The corpus's frame rate.
    projection : (d, q) float, optional
        What the error is measured on: ``parameters @ projection``; default each dimension in units of its
        standard deviation.
    takes : list of (start, stop), optional
        The corpus's takes (default one): a sentence's first and last phone are read whole, but never past its take.
    iterations : int
        Function evaluations of the nonlinear fit (each solves the targets once).

    Returns
    -------
    model : DominanceModel
    report : dict
        ``train_nrmse``: the training sentences' RMS error (projected) over their RMS spread; ``decay_per_s``,
        ``core_fraction``.
    """
    parameters, labels, train, phones, counts = training_set(parameters, labels, spans, "dominance model")
    column = {phone: i for i, phone in enumerate(phones)}
    # a sentence's phones as the corpus has them: the silences it was cut in keep their whole length (within the
    # take), for a phone's core is the middle of all of it; only the sentence's own frames are fitted
    contexts = [whole_runs(labels, a, b, takes) for a, b in spans]
    timed = [_timed([(column[phone], start, stop) for phone, start, stop in segments(labels[lo:hi])], fps)
             for lo, hi in contexts]   # once: every evaluation of the fit reuses them
    targets = parameters[train]
    projection = np.diag(1.0 / (targets.std(0) + 1e-12)) if projection is None else np.asarray(projection, np.float64)
    # the error through the projection in as few columns as the parameters have: ||E P|| = ||E U S|| (P = U S V^T)
    left, singular, _ = np.linalg.svd(projection, full_matrices=False)
    measure = left * singular
    spread = np.sqrt(np.mean((targets @ projection).var(0)) * projection.shape[1] / measure.shape[1]) + 1e-12
    scale = 1.0 / (spread * np.sqrt(len(train) * measure.shape[1]))
    count = len(phones)

    def unpack(x):
        return x[:count], float(np.exp(x[count])), float(1.0 / (1.0 + np.exp(-x[count + 1])))

    def solve(x):
        log_strengths, decay, core = unpack(x)
        shares = np.vstack([_blend(runs, hi - lo, fps, log_strengths, decay, core, count)[a - lo:b - lo]
                            for runs, (lo, hi), (a, b) in zip(timed, contexts, spans)])
        gram = shares.T @ shares
        fitted = np.linalg.solve(gram + 1e-6 * np.trace(gram) / count * np.eye(count), shares.T @ targets)
        return shares, fitted

    def residual(x):
        shares, fitted = solve(x)
        error = (shares @ fitted - targets) @ measure * scale
        return np.concatenate([error.ravel(), STRENGTH_PULL * x[:count] / np.sqrt(count)])

    start = np.concatenate([np.zeros(count), [np.log(20.0), 0.0]])
    solution = least_squares(residual, start, max_nfev=iterations, diff_step=1e-3)
    log_strengths, decay, core = unpack(solution.x)
    shares, fitted = solve(solution.x)
    model = DominanceModel(phones=list(phones), counts=counts,
                           strengths=np.exp(log_strengths - log_strengths.max()), decay_per_s=decay,
                           core_fraction=core, targets=fitted, fps=float(fps))
    nrmse = float(np.sqrt(np.mean(((shares @ fitted - targets) @ measure) ** 2)) / spread)
    log.info(f"dominance model: {count} phones, decay {decay:.1f}/s, core {core:.2f}, training NRMSE {nrmse:.4f}")
    return model, {"train_nrmse": nrmse, "decay_per_s": decay, "core_fraction": core}
