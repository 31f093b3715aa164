"""Phoneme models in MMM space, trajectory synthesis by regularization, and its training.

``reference/algorithms.md`` sections 3.6-3.8 (Ezzat, Geiger, Poggio 2002).

- **Phoneme models** (3.6): per phoneme, the mean ``mu_p`` and diagonal variance ``sigma2_p`` of the analysed
  MMM parameters ``[alpha, beta]`` of its frames. A phoneme never seen in the corpus backs off to its class
  (bilabial, labiodental, rounded vowel, ...; `PHONEME_CLASSES`), and a class never seen to the silence
  model or the global one, with a log message naming it.
- **Trajectory synthesis** (3.7): minimize ``(y - mu)' D' S^-1 D (y - mu) + lam y' W' W y`` with ``D``
  the duration weighting (``D_tt^2 = 1 / duration of the phone at t`` in frames, so each phone counts
  equally), ``S`` the stacked variances and ``W`` the first- or second-order temporal difference. Because
  ``D`` and ``S`` are diagonal and ``W`` acts on each dimension alike, the system splits into one banded
  (tri- or pentadiagonal) system per dimension, solved with `scipy.linalg.solveh_banded`.
- **Training** (3.8): ``log lam`` and ``log sigma2`` by L-BFGS-B on the squared error to analysed held-out
  trajectories (each dimension scaled by its corpus standard deviation), with the adjoint gradients, plus a
  small pull of ``log sigma2`` towards its sample value so few sentences cannot run the variances away;
  ``lam`` one per dimension by default, and the /p b m/ variances held from loosening (`train`: see there why).
- **Targets through the smoother** (`fit_means`, optional): the means refitted so the synthesized training
  trajectories match the analysed ones, since the smoothing falls short of sample-mean targets.
- **Viseme lookup** baseline: per phone, the parameters of the prototype nearest its mean; no trajectory.
"""
import dataclasses
import logging

import numpy as np
from scipy.linalg import solveh_banded

from talkmesh.core.errors import InputError
from talkmesh.core.settings import TrajectorySettings
from talkmesh.mmm.phones import SILENCE, durations, normalized, phone_class, require_frames, segments

log = logging.getLogger("talkmesh")


# ---------------------------------------------------------------------------------------------------------
# Phoneme models


@dataclasses.dataclass
class PhonemeModels:
    """Gaussian targets per phoneme in MMM parameter space, and the trajectory settings.

    Attributes
    ----------
    phones : list of str
        Phones with a model of their own (seen in the corpus), ``SIL`` included.
    means, variances : (n, d) float64
        Per phone, in MMM coordinates ``[alpha, beta]``.
    counts : (n,) int64
        Frames each phone was estimated from.
    class_names : list of str
    class_means, class_variances : (m, d) float64
        Per phoneme class seen in the corpus (the back-off).
    scale : (d,) float64
        Corpus standard deviation per dimension (the training loss's units).
    smoothness : float or (d,) float64
        ``lam``: one for every dimension, or one per dimension (what `train` fits by default).
    order : int
        Order of the temporal difference ``W`` (1 or 2).
    closure_weight : float
        Factor on the data term of /p b m/ frames: the lips must meet there, however short the closure, where
        smoothing alone lets a two-frame closure between open vowels stay ajar.
    sample_means : (n, d) float64 or None
        The phones' sample means when `fit_means` has replaced ``means`` (the viseme-lookup baseline keeps
        using them: it has no smoother to overshoot for).
    """

    phones: list
    means: np.ndarray
    variances: np.ndarray
    counts: np.ndarray
    class_names: list
    class_means: np.ndarray
    class_variances: np.ndarray
    scale: np.ndarray
    smoothness: float = 1.0
    order: int = 2
    closure_weight: float = 1.0
    sample_means: np.ndarray = None

    @property
    def dimensions(self):
        return int(self.means.shape[1])

    def predict(self, labels, fps=None, audio=None):
        """The trajectory of a label sequence (`synthesize_trajectory`), (T, d). ``fps`` and ``audio`` are unused (it
        counts frames, reads phones only): they are :class:`talkmesh.mmm.phone_window.PhoneWindowModel`'s."""
        return synthesize_trajectory(self, labels)

    def smoothness_vector(self, smoothness=None):
        """(d,) float64: ``lam`` of every dimension (``smoothness`` overrides the models' own)."""
        value = self.smoothness if smoothness is None else smoothness
        return np.broadcast_to(np.asarray(value, np.float64), (self.dimensions,)).copy()

    def lookup(self, phone):
        """``(mean (d,), variance (d,), source)`` for a phone, backing off to its class, then silence."""
        phone = normalized(phone)
        if phone in self.phones:
            index = self.phones.index(phone)
            return self.means[index], self.variances[index], phone
        name = phone_class(phone)
        if name in self.class_names:
            index = self.class_names.index(name)
            return self.class_means[index], self.class_variances[index], f"class {name}"
        if SILENCE in self.phones:
            index = self.phones.index(SILENCE)
            return self.means[index], self.variances[index] * 4.0, SILENCE
        return self.class_means.mean(0), self.class_variances.mean(0) * 4.0, "global"

    def targets(self, labels):
        """Per-frame targets of a label sequence.

        Returns
        -------
        means, variances : (T, d) float64
        phone_index : (T,) int64
            Row of `phones` each frame's variance is trained through, -1 for a back-off.
        """
        labels = list(labels)
        means = np.zeros((len(labels), self.dimensions))
        variances = np.zeros_like(means)
        phone_index = np.full(len(labels), -1, np.int64)
        reported = self.__dict__.setdefault("_reported_back_offs", set())  # say it once per model
        for label, start, stop in segments(labels):
            mean, variance, source = self.lookup(label)
            means[start:stop], variances[start:stop] = mean, variance
            phone = normalized(label)
            if phone in self.phones:
                phone_index[start:stop] = self.phones.index(phone)
            elif phone not in reported:
                reported.add(phone)
                log.warning(f"phoneme {str(label)!r} was never seen in the corpus: using the model of {source}")
        return means, variances, phone_index

    def to_arrays(self, prefix="phoneme_"):
        """Arrays for an npz (alongside the MMM), keys starting with ``prefix``."""
        extra = {} if self.sample_means is None else {f"{prefix}sample_means": self.sample_means}
        return extra | {f"{prefix}phones": np.asarray(self.phones, str), f"{prefix}means": self.means,
                f"{prefix}variances": self.variances, f"{prefix}counts": self.counts,
                f"{prefix}class_names": np.asarray(self.class_names, str), f"{prefix}class_means": self.class_means,
                f"{prefix}class_variances": self.class_variances, f"{prefix}scale": self.scale,
                f"{prefix}smoothness": np.asarray(self.smoothness, np.float64), f"{prefix}order": np.int64(self.order),
                f"{prefix}closure_weight": np.float64(self.closure_weight)}

    @classmethod
    def from_arrays(cls, arrays, prefix="phoneme_", source="phoneme models"):
        key = f"{prefix}means"
        if key not in arrays:
            raise InputError(source, "holds no phoneme models", "retrain the phoneme models", stale=source)
        return cls(phones=[str(p) for p in arrays[f"{prefix}phones"]], means=np.asarray(arrays[key]),
                   variances=np.asarray(arrays[f"{prefix}variances"]), counts=np.asarray(arrays[f"{prefix}counts"]),
                   class_names=[str(c) for c in arrays[f"{prefix}class_names"]],
                   class_means=np.asarray(arrays[f"{prefix}class_means"]),
                   class_variances=np.asarray(arrays[f"{prefix}class_variances"]),
                   scale=np.asarray(arrays[f"{prefix}scale"]), smoothness=_smoothness_value(arrays[f"{prefix}smoothness"]),
                   order=int(arrays[f"{prefix}order"]),
                   closure_weight=float(arrays.get(f"{prefix}closure_weight", 1.0)),
                   sample_means=np.asarray(arrays[f"{prefix}sample_means"]) if f"{prefix}sample_means" in arrays
                   else None)


def _smoothness_value(array):
    """A stored ``lam``: a float, or a (d,) array per dimension."""
    array = np.asarray(array, np.float64)
    return float(array) if array.ndim == 0 else array


def segment_cores(labels, fraction):
    """(T,) bool: the central ``fraction`` of every run of one label (at least one frame of each)."""
    mask = np.zeros(len(labels), bool)
    for _, start, stop in segments(labels):
        keep = max(1, int(round((stop - start) * float(fraction))))
        begin = start + (stop - start - keep) // 2
        mask[begin:begin + keep] = True
    return mask


def fit_phoneme_models(parameters, labels, variance_floor=1e-3, smoothness=1.0, order=TrajectorySettings.order,
                       core_fraction=TrajectorySettings.core_fraction, prior_frames=TrajectorySettings.prior_frames):
    """Per-phoneme means and diagonal variances of analysed corpus parameters (defaults: `TrajectorySettings`).

    Parameters
    ----------
    parameters : (T, d) float
        Analysed MMM parameters of the training frames.
    labels : (T,) str
        The phone of each frame (``SIL`` for silence).
    variance_floor : float
        Floor of every variance, as a fraction of the corpus variance of its dimension.
    core_fraction : float
        The statistics come from the central part of each phone segment, this fraction of its frames (at least
        one): the frames at a segment's edges are on their way from or to the neighbours, a transition the
        trajectory synthesis makes itself; counted in, they pull a closure's target open and widen its variance.
    prior_frames : float
        Weight, in frames, of the phone's class in its mean and variance (0: the phone's own statistics alone).
    smoothness : float
        Initial ``lam``.
    order : int
        1 or 2, the order of the smoothness operator.

    Returns
    -------
    PhonemeModels
    """
    parameters = np.asarray(parameters, np.float64)
    labels = np.array([normalized(label) for label in labels])
    if len(parameters) != len(labels):
        raise ValueError(f"{len(parameters)} parameter rows for {len(labels)} labels")
    if len(parameters) == 0:
        raise InputError("phoneme models", "have no analysed frames to learn from", "analyse the corpus first")
    corpus_variance = parameters.var(0) + 1e-12
    floor = variance_floor * corpus_variance
    if core_fraction < 1.0:
        core = segment_cores(labels, core_fraction)
        parameters, labels = parameters[core], labels[core]

    def gaussian(rows):
        mean = rows.mean(0)
        # one frame gives no spread: use the corpus's
        variance = rows.var(0) if len(rows) > 1 else corpus_variance.copy()
        return mean, np.maximum(variance, floor)

    classes = np.array([phone_class(label) or "" for label in labels])
    class_names = sorted(set(classes) - {""})
    class_means, class_variances = [], []
    for name in class_names:
        mean, variance = gaussian(parameters[classes == name])
        class_means.append(mean), class_variances.append(variance)
    phones = sorted(set(labels))
    means, variances, counts = [], [], []
    for phone in phones:
        rows = parameters[labels == phone]
        mean, variance = gaussian(rows)
        name = phone_class(phone)
        if prior_frames > 0 and name in class_names:
            # a phone seen in few frames leans on its class: its mean and spread are shrunk towards the class's
            # as if the class had given it ``prior_frames`` more frames (one frame alone has no spread of its own)
            n, k = len(rows), float(prior_frames)
            index = class_names.index(name)
            own = rows.var(0) if n > 1 else np.zeros_like(mean)
            mean = (n * mean + k * class_means[index]) / (n + k)
            variance = np.maximum((n * own + k * class_variances[index]) / (n + k), floor)
        means.append(mean), variances.append(variance), counts.append(len(rows))
    return PhonemeModels(phones=phones, means=np.array(means), variances=np.array(variances),
                         counts=np.array(counts, np.int64), class_names=class_names,
                         class_means=np.array(class_means).reshape(-1, parameters.shape[1]),
                         class_variances=np.array(class_variances).reshape(-1, parameters.shape[1]),
                         scale=np.sqrt(corpus_variance), smoothness=float(smoothness), order=int(order))


# ---------------------------------------------------------------------------------------------------------
# Trajectory synthesis


def difference_operator(frames, order):
    """Dense ``W_1`` ((T - order), T): rows ``[-1 1]`` (order 1) or ``[1 -2 1]`` (order 2)."""
    operator = np.eye(frames)
    for _ in range(order):
        operator = np.diff(operator, axis=0)
    return operator


def _smoothness_bands(frames, order):
    """``W_1' W_1`` in `solveh_banded` upper form: (order + 1, T)."""
    stencil = np.array([[-1.0, 1.0], [1.0, -2.0, 1.0]][order - 1] if order in (1, 2) else None)
    bands = np.zeros((order + 1, frames))
    for row in range(frames - order):
        for i in range(order + 1):
            for j in range(i, order + 1):
                # entry (row + i, row + j) of W'W, j >= i, sits in band order - (j - i), column row + j
                bands[order - (j - i), row + j] += stencil[i] * stencil[j]
    return bands


def _check_order(order):
    if order not in (1, 2):
        raise ValueError(f"smoothness order must be 1 or 2, got {order}")


def _system(models, labels, smoothness=None, variances=None):
    """Per-dimension banded systems ``(diag(a_k) + lam W'W) y_k = a_k mu_k`` of an utterance."""
    labels = list(labels)
    require_frames(labels)
    _check_order(models.order)
    means, target_variances, phone_index = models.targets(labels)
    if variances is not None:
        known = phone_index >= 0
        target_variances = target_variances.copy()
        target_variances[known] = variances[phone_index[known]]
    weights = 1.0 / durations(labels).astype(np.float64)  # D_tt^2
    if models.closure_weight != 1.0:
        weights[[phone_class(label) == "bilabial" for label in labels]] *= models.closure_weight
    a = weights[:, None] / target_variances
    lam = models.smoothness_vector(smoothness)
    bands = _smoothness_bands(len(labels), models.order) if len(labels) > models.order else None
    return means, a, lam, bands, phone_index


def _solve(a, lam, bands, rhs):
    """Solve ``(diag(a_k) + lam_k W'W) x_k = rhs_k`` for every dimension k. a, rhs: (T, d); lam: (d,)."""
    if bands is None:
        return rhs / a
    out = np.empty_like(rhs)
    for k in range(a.shape[1]):
        out[:, k] = _solve_dimension(a[:, k], lam[k], bands, rhs[:, k])
    return out


def _solve_dimension(a, lam, bands, rhs):
    """Solve ``(diag(a) + lam W'W) x = rhs`` of one dimension: a (T,), lam a number, rhs (T,) or (T, p)."""
    if bands is None:
        return rhs / (a if rhs.ndim == 1 else a[:, None])
    system = lam * bands
    system[-1] = system[-1] + a
    return solveh_banded(system, rhs, check_finite=False)


def synthesize_trajectory(models, labels, smoothness=None):
    """The MMM parameter trajectory of a phone sequence.

    Parameters
    ----------
    models : PhonemeModels
    labels : (T,) str
        The phone of each video frame (``SIL`` for silence), from the utterance's alignment.
    smoothness : float or (d,) float, optional
        ``lam`` (default ``models.smoothness``).

    Returns
    -------
    (T, d) float64

    Raises
    ------
    InputError
        If the utterance has no frames.
    """
    means, a, lam, bands, _ = _system(models, labels, smoothness)
    return _solve(a, lam, bands, a * means)


def system_matrix(models, labels, dimension, smoothness=None):
    """Dense ``D' S^-1 D + lam W'W`` of one dimension (for checking the banded solve). (T, T)"""
    means, a, lam, bands, _ = _system(models, labels, smoothness)
    operator = difference_operator(len(labels), models.order)
    return np.diag(a[:, dimension]) + lam[dimension] * operator.T @ operator


# ---------------------------------------------------------------------------------------------------------
# Training


def trajectory_loss(models, utterances, log_smoothness=None, log_variances=None, with_gradient=True,
                    per_dimension=False):
    """Squared error of synthesized against analysed trajectories, and its gradient (3.8).

    Parameters
    ----------
    models : PhonemeModels
    utterances : list of (labels (T,) str, z (T, d) float)
    log_smoothness : float or (d,) float, optional
        ``log lam``, shared or per dimension (default the models').
    log_variances : (n, d) float, optional
        ``log sigma2`` of the models' phones (default theirs).
    per_dimension : bool
        Return the loss per dimension, (d,), instead of its sum.

    Returns
    -------
    loss : float or (d,) float64
        ``sum ((y - z) / scale)^2`` over utterances, frames (and dimensions).
    gradient_log_smoothness : float or (d,) float64
        Shaped like ``log_smoothness`` (like the models' ``smoothness`` when it is not given).
    gradient_log_variances : (n, d) float64
    """
    shared = np.ndim(models.smoothness if log_smoothness is None else log_smoothness) == 0
    lam = models.smoothness_vector(None if log_smoothness is None else np.exp(log_smoothness))
    variances = models.variances if log_variances is None else np.exp(log_variances)
    weight = 1.0 / models.scale ** 2
    loss = np.zeros(models.dimensions)
    gradient_lam = np.zeros(models.dimensions)
    gradient_variances = np.zeros_like(variances)
    for labels, z in utterances:
        means, a, _, bands, phone_index = _system(models, labels, lam, variances)
        y = _solve(a, lam, bands, a * means)
        error = y - np.asarray(z, np.float64)
        loss += np.sum(weight * error ** 2, axis=0)
        if not with_gradient or bands is None:
            continue
        g = _solve(a, lam, bands, 2 * weight * error)  # adjoint: A g = dL/dy (A symmetric)
        gradient_lam -= np.sum(g * _apply_bands(bands, y), axis=0)
        # dA/dsigma2 = -a/sigma2 on the diagonal, db/dsigma2 = -a mu/sigma2: dL/dsigma2 = g.(-a/sigma2)(mu - y)
        known = phone_index >= 0
        contribution = g * (-a / variances[np.maximum(phone_index, 0)]) * (means - y)
        np.add.at(gradient_variances, phone_index[known], contribution[known])
    gradient_lam = gradient_lam * lam  # chain rule to the log parameters
    if shared:
        gradient_lam = float(gradient_lam.sum())
    return (loss if per_dimension else float(loss.sum())), gradient_lam, gradient_variances * variances


def _apply_bands(bands, y):
    """``W'W y`` from the upper banded form; y (T, d)."""
    order = bands.shape[0] - 1
    out = bands[order][:, None] * y
    for offset in range(1, order + 1):
        band = bands[order - offset, offset:][:, None]  # entries (t, t + offset)
        out[:-offset] += band * y[offset:]
        out[offset:] += band * y[:-offset]
    return out


SMOOTHNESS_GRID = 10.0 ** np.arange(-9.0, 4.5, 0.5)
"""Starting values tried for ``lam`` before gradient descent (the loss is not convex in ``log lam``)."""


def best_smoothness_on_grid(models, utterances, per_dimension=True, grid=SMOOTHNESS_GRID):
    """The ``lam`` of a grid with the least loss on ``utterances``: per dimension, or one for all. (d,) or float."""
    losses = np.array([trajectory_loss(models, utterances, np.full(models.dimensions, np.log(value)),
                                       with_gradient=False, per_dimension=True)[0] for value in grid])
    if per_dimension:
        return grid[np.argmin(losses, axis=0)]
    return float(grid[np.argmin(losses.sum(axis=1))])


def train(models, utterances, validation=None, iterations=100, variance_pull=1e-2, train_variances=True,
          per_dimension=True, hold_closure_variances=False):
    """Fit the smoothness ``lam`` and the phone variances to analysed held-out trajectories.

    ``lam`` starts from the best value of `SMOOTHNESS_GRID`, then L-BFGS-B descends on ``log lam`` and
    ``log sigma2`` with the adjoint gradients. One ``lam`` per dimension is the default: the MMM coordinates
    differ in spread by four orders of magnitude, and the smoothing a shared ``lam`` gives a dimension,
    ``lam sigma2 d``, grows with its spread, so a shared one over-smooths the few dimensions that carry the mouth's
    opening while the many small ones set it (the loss, in units of each dimension's spread, is theirs).

    Parameters
    ----------
    models : PhonemeModels
        Means and starting variances from `fit_phoneme_models` (means stay fixed).
    utterances : list of (labels (T,) str, z (T, d) float)
        Held-out corpus sentences and their analysed parameters.
    validation : list of (labels, z), optional
        Reported before and after, to see over-fitting.
    iterations : int
        L-BFGS-B iterations at most (0: the grid's best ``lam`` only).
    variance_pull : float
        Weight (per parameter, relative to the loss's frames x dimensions) of ``(log sigma2 - log s2_0)^2``.
    train_variances, per_dimension : bool
        False trains ``lam`` only; one ``lam`` per dimension (default) or one shared.
    hold_closure_variances : bool
        The /p b m/ variances may tighten, not loosen: the loss barely sees a two-frame closure, and freely
        trained they loosened until the lips stayed ajar (studio seed 1, 90 s: its test sentences closed 8 of 17).

    Returns
    -------
    models : PhonemeModels
        A copy with the trained ``smoothness`` and ``variances``.
    report : dict
        Loss per frame and dimension before (at the models' own ``lam``) and after, the trained ``lam``
        (median and range), iterations used.
    """
    if not utterances:
        raise InputError("trajectory training", "has no held-out sentences", "hold out some corpus sentences")
    start_log_variances = np.log(models.variances)
    count = sum(len(labels) for labels, _ in utterances) * models.dimensions
    pull = variance_pull * count / start_log_variances.size
    lams = models.dimensions if per_dimension else 1

    def objective(vector):
        log_lam = vector[:lams] if per_dimension else vector[0]
        log_variances = vector[lams:].reshape(start_log_variances.shape) if train_variances else start_log_variances
        loss, grad_lam, grad_variances = trajectory_loss(models, utterances, log_lam, log_variances)
        difference = log_variances - start_log_variances
        loss = loss / count + pull / count * float(np.sum(difference ** 2))
        gradient = [np.atleast_1d(grad_lam) / count]
        if train_variances:
            gradient.append((grad_variances / count + 2 * pull / count * difference).ravel())
        return loss, np.concatenate(gradient)

    before = trajectory_loss(models, utterances, with_gradient=False)[0] / count
    grid_lam = np.atleast_1d(np.log(best_smoothness_on_grid(models, utterances, per_dimension)))
    start = np.concatenate([grid_lam, start_log_variances.ravel() if train_variances else []])
    nit, vector = 0, start
    if iterations > 0:
        from scipy.optimize import minimize  # training only: synthesis stays light to import
        held = np.array([hold_closure_variances and phone_class(phone) == "bilabial" for phone in models.phones])
        upper = np.where(held[:, None], np.maximum(start_log_variances, -30.0), 30.0).ravel()
        result = minimize(objective, start, jac=True, method="L-BFGS-B", options={"maxiter": int(iterations)},
                          bounds=[(-25, 12)] * lams + [(-30, float(high)) for high in upper[:len(start) - lams]])
        nit, vector = int(result.nit), result.x
    lam = np.exp(vector[:lams]) if per_dimension else float(np.exp(vector[0]))
    trained = dataclasses.replace(models, smoothness=lam,
                                  variances=np.exp(vector[lams:].reshape(start_log_variances.shape))
                                  if train_variances else models.variances.copy())
    after = trajectory_loss(trained, utterances, with_gradient=False)[0] / count
    values = np.atleast_1d(lam)
    report = {"loss_before": float(before), "loss_after": float(after), "smoothness_median": float(np.median(values)),
              "smoothness_min": float(values.min()), "smoothness_max": float(values.max()), "iterations": nit}
    if validation:
        frames = sum(len(labels) for labels, _ in validation) * models.dimensions
        report["validation_before"] = trajectory_loss(models, validation, with_gradient=False)[0] / frames
        report["validation_after"] = trajectory_loss(trained, validation, with_gradient=False)[0] / frames
    log.info(f"trajectory training: loss {before:.4f} -> {after:.4f}, lambda median {np.median(values):.3g} "
             f"({values.min():.3g}..{values.max():.3g}), {nit} iterations")
    return trained, report


def fit_means(models, utterances, pull=3.0):
    """Phone targets that the trajectory synthesis carries closest to analysed sentences (least squares).

    The sample means of 3.6 are where each phone's frames sit on average, but the synthesis does not reach its
    targets: the smoothness pulls every phone towards its neighbours, so a vowel's synthesized opening falls
    short of its corpus frames' (on the demo corpus's test sentences the synthesized inner-lip gap of the
    widest fifth of frames was 0.82 of the analysed one). With ``lam`` and the variances fixed the trajectory
    is linear in the means, ``y_k = A_k^-1 diag(a_k) M mu_k`` per dimension ``k`` (``M`` the frame-to-phone
    indicator), so the means that best reproduce ``utterances`` solve one small least-squares problem per
    dimension; they overshoot where the smoothing would undershoot. ``pull`` keeps them near the sample means
    (a ridge term, in frames: as if each phone's sample mean were seen that many more times), so a phone
    seen in few frames cannot run off.

    Parameters
    ----------
    models : PhonemeModels
        Trained (its ``smoothness`` and variances are used as they stand).
    utterances : list of (labels (T,) str, z (T, d) float)
        Sentences and their analysed parameters: the training sentences the means came from.
    pull : float
        Ridge weight towards the models' own means (> 0).

    Returns
    -------
    PhonemeModels
        A copy with the fitted ``means`` and the sample ones in ``sample_means`` (classes, variances and
        smoothness unchanged).
    """
    if pull <= 0:
        raise ValueError(f"the pull towards the sample means must be positive, got {pull}")
    count, dimensions = models.means.shape
    normal = np.zeros((dimensions, count, count))
    right = np.zeros((dimensions, count))
    for labels, z in utterances:
        means, a, lam, bands, phone_index = _system(models, labels)
        z = np.asarray(z, np.float64)
        known = phone_index >= 0
        present = np.unique(phone_index[known])
        column = np.searchsorted(present, phone_index[known])
        rows = np.flatnonzero(known)
        for k in range(dimensions):
            # columns: the response of the trajectory to each present phone's mean, then to the fixed back-offs
            rhs = np.zeros((len(labels), len(present) + 1))
            rhs[rows, column] = a[rows, k]
            rhs[~known, -1] = a[~known, k] * means[~known, k]
            response = _solve_dimension(a[:, k], lam[k], bands, rhs)
            basis, offset = response[:, :-1], response[:, -1]
            normal[k][np.ix_(present, present)] += basis.T @ basis
            right[k, present] += basis.T @ (z[:, k] - offset)
    fitted = np.empty_like(models.means)
    for k in range(dimensions):
        fitted[:, k] = np.linalg.solve(normal[k] + pull * np.eye(count), right[k] + pull * models.means[:, k])
    sample = models.means if models.sample_means is None else models.sample_means
    return dataclasses.replace(models, means=fitted, sample_means=sample)


# ---------------------------------------------------------------------------------------------------------
# Baseline


def viseme_lookup(models, prototype_parameters, labels):
    """Baseline trajectory: each frame takes the prototype nearest its phone's mean (no trajectory model).

    Parameters
    ----------
    models : PhonemeModels
    prototype_parameters : (N, d) float
        ``MorphableModel.prototype_parameters()``.
    labels : (T,) str

    Returns
    -------
    (T, d) float64
        Piecewise constant.
    """
    labels = list(labels)
    require_frames(labels)
    if models.sample_means is not None:  # targets fitted through the smoother overshoot; a lookup wants the means
        models = dataclasses.replace(models, means=models.sample_means)
    means, _, _ = models.targets(labels)
    prototypes = np.asarray(prototype_parameters, np.float64)
    out = np.empty_like(means)
    for label, start, stop in segments(labels):
        # distance in the coordinates as they stand (flow pixels, image intensities: the PCA keeps both), not
        # in units of each coordinate's spread, where the many small coordinates outvote the few that shape
        # the mouth and every phone picks the same middling prototype
        distance = np.sum((prototypes - means[start]) ** 2, axis=1)
        out[start:stop] = prototypes[np.argmin(distance)]
    return out
