"""MMM analysis (``reference/algorithms.md`` 3.5): a frame's ``alpha`` and ``beta`` by projection, linear least
squares, then Levenberg-Marquardt with the analytic Jacobian in the mouth mask.
"""
import dataclasses
import logging

import cv2
import numpy as np

from talkmesh.core.progress import Progress
from talkmesh.corpus import flow
from talkmesh.io.exr import FlowSource
from talkmesh.io.video import FrameSource
from talkmesh.mmm.morphable import to_float_image
from talkmesh.mmm.warp import _invert_flow, _synthesis_arrays, _warp_each, synthetic_flow

log = logging.getLogger("talkmesh")


@dataclasses.dataclass
class AnalysisResult:
    """Parameters of corpus frames and how well they reproduce them.

    Attributes
    ----------
    frames : (n,) int64
        Corpus frame indices.
    parameters : (n, Ks + Kt) float64
        ``[alpha, beta]`` per frame.
    psnr_db : (n,) float64
        Analysis→synthesis PSNR in the mouth mask.
    """

    frames: np.ndarray
    parameters: np.ndarray
    psnr_db: np.ndarray


class _Analyzer:
    """Precomputed pieces for fitting many frames with one model.

    The fit works in float32 with one BLAS-friendly normal-equation product per iteration; it is meant to
    run one frame per core (chunks in parallel), with a single-threaded BLAS (``OPENBLAS_NUM_THREADS=1``):
    a multi-threaded BLAS on these small products is several times slower on a loaded machine.
    """

    def __init__(self, model, prior, iterations, inverse_iterations):
        self.model = model
        self.prior = float(prior)
        self.iterations = int(iterations)
        self.inverse_iterations = int(inverse_iterations)
        width, height = model.size
        self.mask_index = np.flatnonzero(model.mask.ravel())
        masked_flow = model.shape_basis.reshape(height * width, 2, -1)[self.mask_index].reshape(
            -1, model.shape_dimensions).astype(np.float64)
        self.masked_shape_mean = model.shape_mean.reshape(height * width, 2)[self.mask_index].ravel()
        self.flow_projector = np.linalg.pinv(masked_flow)
        basis = model.shape_basis.reshape(height, width, 2 * model.shape_dimensions)
        # cv2.remap takes at most 4 channels per call: split once, contiguous
        self.shape_basis_parts = [np.ascontiguousarray(basis[..., c:c + 4]) for c in range(0, basis.shape[2], 4)]
        self.texture_to_weights = model.texture_to_weights.astype(np.float32)
        # prior: sum_k prior * (x_k / scale_k)^2, scale the coordinate's spread over the prototypes
        self.prior_weights = self.prior / np.maximum(model.parameter_scale, 1e-12) ** 2

    def target(self, frame):
        width, height = self.model.size
        return to_float_image(frame).reshape(height * width, 3)[self.mask_index].ravel()

    def start(self, target, flow_field):
        """Shape from projecting the corpus flow, then texture by linear least squares (3.5 steps 1-2)."""
        model = self.model
        width, height = model.size
        masked = np.asarray(flow_field, np.float64).reshape(height * width, 2)[self.mask_index].ravel()
        alpha = self.flow_projector @ (masked - self.masked_shape_mean)
        warped, _, _ = self.warped_prototypes(alpha)
        design = warped @ self.texture_to_weights
        offset = warped.sum(1) / model.prototype_count
        normal = (design.T @ design).astype(np.float64) + np.diag(self.prior_weights[model.shape_dimensions:])
        beta = np.linalg.solve(normal, (design.T @ (target - offset)).astype(np.float64))
        return np.concatenate([alpha, beta])

    def warped_prototypes(self, alpha):
        """(3 * masked pixels, N) float32 warped prototypes; the inverse flow; all pixels (h, w, 3, N)."""
        model = self.model
        width, height = model.size
        inverse = _invert_flow(synthetic_flow(model, alpha), self.inverse_iterations)
        flows, images = _synthesis_arrays(model)
        full = np.empty((height, width, 3, model.prototype_count), np.float32)
        _warp_each(inverse, flows, images, full)
        warped = full.reshape(height * width, -1)[self.mask_index].reshape(-1, model.prototype_count)
        return warped, inverse, full

    def evaluate(self, parameters, target):
        """Residual (3 * masked pixels,) float32 and Jacobian (3 * masked pixels, Ks + Kt) float32."""
        model = self.model
        width, height = model.size
        alpha, beta = model.split(parameters)
        warped, inverse, full = self.warped_prototypes(alpha)
        weights = model.texture_weights(beta).astype(np.float32)
        residual = warped @ weights - target
        # d I^s / d alpha_k (s) = -grad I^s(s) . U_k(p), p the reference point of s: the synthetic texture
        # moves with the synthetic flow.
        image = full @ weights
        gradient_x = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=1, scale=0.5).reshape(height * width, 3)
        gradient_y = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=1, scale=0.5).reshape(height * width, 3)
        map_x, map_y = flow.sampling_maps(inverse)
        basis = _remap_parts(self.shape_basis_parts, map_x, map_y).reshape(height * width, 2, -1)
        basis = basis[self.mask_index]
        gx, gy = gradient_x[self.mask_index], gradient_y[self.mask_index]
        jacobian = np.empty((len(residual), model.dimensions), np.float32)
        shape_part = jacobian[:, :model.shape_dimensions].reshape(len(self.mask_index), 3, -1)
        np.multiply(gx[:, :, None], basis[:, None, 0, :], out=shape_part)
        shape_part += gy[:, :, None] * basis[:, None, 1, :]
        np.negative(shape_part, out=shape_part)
        jacobian[:, :model.shape_dimensions] = shape_part.reshape(len(residual), -1)
        jacobian[:, model.shape_dimensions:] = warped @ self.texture_to_weights
        return residual, jacobian

    def cost(self, residual, parameters):
        return float(residual @ residual) + float(parameters @ (self.prior_weights * parameters))

    def fit(self, frame, flow_field):
        """``(parameters (Ks + Kt,) float64, PSNR dB in the mask)`` of one crop, by Levenberg-Marquardt."""
        target = self.target(frame)
        parameters = self.start(target, flow_field)
        residual, jacobian = self.evaluate(parameters, target)
        cost, damping = self.cost(residual, parameters), 1e-3
        for _ in range(self.iterations):
            normal = (jacobian.T @ jacobian).astype(np.float64) + np.diag(self.prior_weights)
            gradient = (jacobian.T @ residual).astype(np.float64) + self.prior_weights * parameters
            diagonal = np.diag(normal).copy() + 1e-12
            accepted = False
            for _ in range(4):
                trial = parameters + np.linalg.solve(normal + damping * np.diag(diagonal), -gradient)
                trial_residual, trial_jacobian = self.evaluate(trial, target)
                trial_cost = self.cost(trial_residual, trial)
                if trial_cost < cost:
                    gain = (cost - trial_cost) / max(cost, 1e-30)
                    parameters, residual, jacobian, cost = trial, trial_residual, trial_jacobian, trial_cost
                    damping, accepted = damping / 3, True
                    break
                damping *= 4
            if not accepted or gain < 1e-3:
                break
        mse = float(residual @ residual) / len(residual)
        return parameters, (float("inf") if mse == 0 else 10 * np.log10(1 / mse))


def _remap_parts(parts, map_x, map_y):
    """`cv2.remap` of a many-channel image given as contiguous parts of at most 4 channels, concatenated."""
    out = [cv2.remap(part, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE) for part in parts]
    return np.concatenate([part[..., None] if part.ndim == 2 else part for part in out], axis=2)


def analyze(model, frame, flow_field, prior=1e-3, iterations=8, inverse_iterations=10):
    """Shape and texture coordinates that reproduce one mouth crop.

    Parameters
    ----------
    model : MorphableModel
    frame : (h, w, 3) uint8 or float in [0, 1]
        A stabilized mouth crop.
    flow_field : (h, w, 2) float
        Its flow from the reference crop (the corpus flow), for the start.
    prior : float
        Weight of the Gaussian prior ``sum (x_k / scale_k)^2`` that keeps coordinates near the prototypes'
        range (``scale`` is their spread over the prototypes).
    iterations : int
        Levenberg-Marquardt iterations at most.

    Returns
    -------
    alpha : (Ks,) float64
    beta : (Kt,) float64
    """
    parameters, _ = _Analyzer(model, prior, iterations, inverse_iterations).fit(frame, flow_field)
    return model.split(parameters)


def analyze_frames(model, mouth_frames, flows, start=0, stop=None, prior=1e-3, iterations=8,
                   inverse_iterations=10):
    """Analyze a range of corpus frames (a chunk), streamed.

    Parameters
    ----------
    model : MorphableModel
    mouth_frames : str, Path, VideoReader or (T, h, w, 3) array
    flows : chunk paths or (T, h, w, 2) array
    start, stop : int
        Half-open frame range (default all).

    Returns
    -------
    AnalysisResult
    """
    frames = FrameSource(mouth_frames)
    flow_source = FlowSource(flows)
    stop = frames.frame_count if stop is None else min(int(stop), frames.frame_count)
    start = int(start)
    analyzer = _Analyzer(model, prior, iterations, inverse_iterations)
    parameters, quality = [], []
    progress = Progress(f"mmm analysis {start}..{stop}", stop - start)
    for index, frame in frames:
        if index < start:
            continue
        if index >= stop:
            break
        fitted, psnr = analyzer.fit(frame, flow_source[index])
        parameters.append(fitted)
        quality.append(psnr)
        progress.update()
    progress.close()
    return AnalysisResult(frames=np.arange(start, stop, dtype=np.int64),
                          parameters=np.asarray(parameters).reshape(-1, model.dimensions),
                          psnr_db=np.asarray(quality, np.float64))
