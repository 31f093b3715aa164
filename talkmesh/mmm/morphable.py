"""Ezzat's Multidimensional Morphable Model of the mouth: prototypes, shape and texture PCA, synthesis, analysis.

``reference/algorithms.md`` section 3. The model lives in the stabilized mouth crop (the ``mouth_box`` of the
stabilize stage, at the analysis size); every image here is that crop, ``(h, w, 3)`` float32 BGR in [0, 1].

- **Prototypes** (3.1): PCA of the (grey, half-size) mouth images, k-means with ``n_prototypes`` clusters in
  PCA space, and for each cluster the real corpus frame nearest its centre. The reference prototype ``I_0`` is
  the frame the corpus flows start from (frame 0 of the flow stage, ``reference(p) ≈ frame(p + C(p))``); it
  replaces the prototype of its own cluster.
- **Prototype flows** (3.2): ``C_i`` from ``I_0`` to ``I_i``, either the corpus's direct flow or the
  concatenation of frame-to-frame flows along the shortest path through the corpus (k-nearest-neighbour graph
  in PCA space plus consecutive frames, squared distances), whichever warps ``I_i`` back onto ``I_0`` better.
- **Parameters** (3.3): ``alpha`` are PCA coordinates of the prototype flows and ``beta`` of the prototype
  images. Both map linearly to prototype weights summing to one, ``w = 1/N + Q coordinates``, so synthesis
  stays "warp every prototype and blend".
- **Synthesis** (3.4): the synthetic flow ``C^s = mean + U alpha``; the backward form of the re-oriented
  prototype warps (the synthetic flow is inverted once by fixed-point iteration, then every prototype is
  sampled through ``p -> p + C_i(p)``), fused with the blend in one numba kernel; the forward form (bilinear
  splatting of ``D_i = W(C^s - C_i, C_i)`` and of the prototypes, then hole filling) is kept as
  ``method="forward"``, the literal one, for checking.
- **Analysis** (3.5): ``alpha`` from projecting the frame's corpus flow, ``beta`` by linear least squares,
  then Levenberg-Marquardt on both with the analytic Jacobian (``beta`` columns are the warped prototypes;
  ``alpha`` columns ``-grad I^s . U_k`` carried into the synthetic frame), in the mouth mask.

Memory is bounded by the crop size times the prototype count: the corpus is streamed (frames from a video
reader, flows chunk file by chunk file), never held whole.
"""
import dataclasses
import json
import logging
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress
from talkmesh.corpus import flow
from talkmesh.io.exr import FlowSource
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.video import FrameSource

log = logging.getLogger("talkmesh")

MODEL_FORMAT = "talkmesh-mmm-1"
MIN_FRAMES_PER_PROTOTYPE = 2
"""A corpus needs at least this many training frames per prototype, or prototype selection is meaningless."""


# ---------------------------------------------------------------------------------------------------------
# The model


@dataclasses.dataclass
class MorphableModel:
    """A multidimensional morphable model of the mouth crop.

    Attributes
    ----------
    prototype_frames : (N,) int64
        Corpus frame of each prototype; ``[0]`` is the reference.
    prototype_images : (N, h, w, 3) float32
        The prototypes, BGR in [0, 1].
    prototype_flows : (N, h, w, 2) float32
        ``C_i`` from the reference to prototype i on the reference grid (``C_0 = 0``), in pixels.
    flow_kinds : (N,) str
        ``"reference"``, ``"direct"`` or ``"concatenated"``: where each prototype flow came from.
    shape_mean : (h * w * 2,) float32
    shape_basis : (h * w * 2, Ks) float32
        Orthonormal columns; ``C^s = shape_mean + shape_basis @ alpha``.
    shape_to_weights : (N, Ks) float64
        ``Q_s``: prototype weights ``1/N + Q_s alpha``.
    texture_mean, texture_basis, texture_to_weights :
        Likewise for the prototype images, ``(h * w * 3,)``, ``(h * w * 3, Kt)``, ``(N, Kt)``.
    shape_scale, texture_scale : (Ks,), (Kt,) float64
        Standard deviation of each coordinate over the prototypes (the analysis prior's scale).
    mask : (h, w) bool
        The mouth mask (an ellipse inscribed in the crop) where analysis fits and metrics measure.
    mouth_box : (4,) int64
        ``x0, y0, x1, y1`` of the crop in the stabilized analysis-size frame.
    info : dict
        How the model was built (settings, sizes, warp-back errors); JSON-serializable, and the same
        for the same corpus and settings (no timings), so rebuilt models are byte-identical.
    """

    prototype_frames: np.ndarray
    prototype_images: np.ndarray
    prototype_flows: np.ndarray
    flow_kinds: np.ndarray
    shape_mean: np.ndarray
    shape_basis: np.ndarray
    shape_to_weights: np.ndarray
    shape_scale: np.ndarray
    texture_mean: np.ndarray
    texture_basis: np.ndarray
    texture_to_weights: np.ndarray
    texture_scale: np.ndarray
    mask: np.ndarray
    mouth_box: np.ndarray
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def size(self):
        """(width, height) of the mouth crop."""
        return int(self.prototype_images.shape[2]), int(self.prototype_images.shape[1])

    @property
    def prototype_count(self):
        return int(self.prototype_images.shape[0])

    @property
    def shape_dimensions(self):
        return int(self.shape_basis.shape[1])

    @property
    def texture_dimensions(self):
        return int(self.texture_basis.shape[1])

    @property
    def dimensions(self):
        """Length of the stacked parameter vector ``[alpha, beta]``."""
        return self.shape_dimensions + self.texture_dimensions

    @property
    def parameter_scale(self):
        """(Ks + Kt,) float64: standard deviation of each stacked coordinate over the prototypes."""
        return np.concatenate([self.shape_scale, self.texture_scale])

    def shape_weights(self, alpha):
        """(N,) prototype weights of shape coordinates (sum to one)."""
        return 1.0 / self.prototype_count + self.shape_to_weights @ np.asarray(alpha, np.float64)

    def texture_weights(self, beta):
        """(N,) prototype blending weights of texture coordinates (sum to one)."""
        return 1.0 / self.prototype_count + self.texture_to_weights @ np.asarray(beta, np.float64)

    def prototype_parameters(self):
        """(N, Ks + Kt) float64: the ``[alpha, beta]`` that synthesize each prototype exactly."""
        height, width = self.prototype_images.shape[1:3]
        flows = self.prototype_flows.reshape(len(self.prototype_flows), -1).astype(np.float64)
        images = self.prototype_images.reshape(len(self.prototype_images), -1).astype(np.float64)
        alpha = (flows - self.shape_mean) @ self.shape_basis
        beta = (images - self.texture_mean) @ self.texture_basis
        return np.hstack([alpha, beta])

    def split(self, parameters):
        """``(alpha, beta)`` of a stacked ``(..., Ks + Kt)`` parameter array."""
        parameters = np.asarray(parameters)
        return parameters[..., :self.shape_dimensions], parameters[..., self.shape_dimensions:]

    def save(self, path):
        """Write the model as an uncompressed npz, atomically."""
        arrays = {field.name: getattr(self, field.name) for field in dataclasses.fields(self) if field.name != "info"}
        arrays["flow_kinds"] = np.asarray(self.flow_kinds, dtype=str)
        arrays["info_json"] = np.array(json.dumps(dict(self.info, format=MODEL_FORMAT)))
        write_npz(path, arrays)


def load_model(path):
    """Read a model written by `MorphableModel.save`.

    Extra keys (for example phoneme models saved beside it) are ignored.

    Raises
    ------
    InputError
        If the file is not an MMM npz or lacks a field.
    """
    path = Path(path)
    names = [field.name for field in dataclasses.fields(MorphableModel) if field.name != "info"]
    # every member read whole, so its CRC is checked: a damaged model is stale, to be built again
    archive = read_npz(path, "rebuild the morphable model")
    missing = [name for name in names + ["info_json"] if name not in archive]
    if missing:
        raise InputError(path, f"is not an MMM model (missing {', '.join(missing)})",
                         "rebuild the morphable model", stale=path)
    values = {name: archive[name] for name in names}
    info = json.loads(str(archive["info_json"]))
    if info.get("format") != MODEL_FORMAT:
        raise InputError(path, f"has model format {info.get('format')!r}, this code reads {MODEL_FORMAT!r}",
                         "rebuild the morphable model with this code", stale=path)
    return MorphableModel(**values, info=info)


def mouth_mask(size):
    """The mouth mask of a crop: the ellipse inscribed in it. (h, w) bool for ``size = (w, h)``."""
    width, height = int(size[0]), int(size[1])
    y, x = np.mgrid[0:height, 0:width]
    return ((x - (width - 1) / 2) / (width / 2)) ** 2 + ((y - (height - 1) / 2) / (height / 2)) ** 2 <= 1.0


def to_float_image(frame):
    """(h, w, 3) float32 in [0, 1] of a uint8 BGR frame (float frames pass through)."""
    frame = np.asarray(frame)
    if frame.dtype == np.uint8:
        return frame.astype(np.float32) * np.float32(1 / 255)
    return frame.astype(np.float32, copy=False)


def to_uint8_image(image):
    """(h, w, 3) uint8 of a float image in [0, 1]."""
    return np.clip(np.asarray(image) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def psnr_db(image, truth, mask=None):
    """Peak signal-to-noise ratio (dB, peak 1) of a float image against the truth, inside ``mask``."""
    difference = np.asarray(image, np.float64) - np.asarray(truth, np.float64)
    if mask is not None:
        difference = difference[np.asarray(mask, bool)]
    mse = float(np.mean(difference ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


# ---------------------------------------------------------------------------------------------------------
# Corpus access, streamed


# ---------------------------------------------------------------------------------------------------------
# Build


def build_model(mouth_frames, flows, n_prototypes=46, train_frames=None, mouth_box=None, selection_variance=0.95,
                selection_components=30, neighbours=8, edge_power=2.0, flow_method="dis_medium",
                shape_components=None, texture_components=None, seed=0):
    """Build the MMM from the stabilized mouth crops of a corpus and its flows from the reference crop.

    Parameters
    ----------
    mouth_frames : str, Path, VideoReader or (T, h, w, 3) uint8
        The mouth crops (``results/corpus/mouth.mkv``); streamed, read a few times.
    flows : sequence of chunk paths, or (T, h, w, 2) float32
        Flow from the reference crop (frame 0) to every crop, ``reference(p) ≈ frame(p + C(p))``.
    n_prototypes : int
        Number of prototypes N, the reference included.
    train_frames : (T,) bool or (k,) int, optional
        Frames the model may learn from (default all); held-out frames are never prototypes or path nodes.
    mouth_box : (4,) int, optional
        Where the crop sits in the stabilized frame (kept in the model for pasting).
    selection_variance, selection_components : float, int
        PCA of the grey half-size crops for selection keeps the components covering this fraction of the
        variance, at most this many.
    neighbours : int
        k of the k-nearest-neighbour graph for flow concatenation.
    edge_power : float
        Edge weight = PCA distance to this power (2 favours many small steps).
    flow_method : str
        Flow method (`talkmesh.corpus.flow.METHODS`) for the frame-to-frame steps of concatenated flows.
    shape_components, texture_components : int, optional
        PCA components kept (default all, N - 1).
    seed : int
        k-means seed.

    Returns
    -------
    MorphableModel

    Raises
    ------
    InputError
        If the corpus is too short for the number of prototypes, or frames and flows disagree.
    """
    started = time.perf_counter()
    frames = FrameSource(mouth_frames)
    flow_source = FlowSource(flows)
    n_prototypes = int(n_prototypes)
    if n_prototypes < 2:
        raise InputError("mmm.prototypes", f"is {n_prototypes}", "use at least 2 prototypes (46 in the paper)")
    if flow_source.frame_count != frames.frame_count:
        raise InputError(frames.name, f"has {frames.frame_count} frames but there are flows for "
                                      f"{flow_source.frame_count}", "rebuild the flows from this mouth video",
                         stale=flow_source.paths[0] if flow_source.paths else None)
    train = _train_mask(train_frames, frames.frame_count)
    train[0] = True  # the reference is the flows' origin; it is always part of the model
    if train.sum() < MIN_FRAMES_PER_PROTOTYPE * n_prototypes:
        raise InputError(frames.name, f"has {int(train.sum())} training frames, too few for {n_prototypes} "
                                      f"prototypes (at least {MIN_FRAMES_PER_PROTOTYPE * n_prototypes} needed)",
                         f"give a longer corpus, or lower mmm.prototypes to at most "
                         f"{max(int(train.sum()) // MIN_FRAMES_PER_PROTOTYPE, 2)}")

    # 3.1: PCA of the grey half-size crops, streamed (covariance accumulated), then k-means.
    coordinates, reference_shape = _selection_coordinates(frames, train, selection_variance, selection_components)
    timings = {"selection_pca_s": time.perf_counter() - started}
    train_index = np.flatnonzero(train)
    points = coordinates[train_index].astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    cv2.setRNGSeed(int(seed))
    _, assignment, centres = cv2.kmeans(points, n_prototypes, None, criteria, 10, cv2.KMEANS_PP_CENTERS)
    assignment = assignment.ravel()
    chosen = []
    for cluster in range(n_prototypes):
        members = np.flatnonzero(assignment == cluster)
        if len(members) == 0:
            continue
        nearest = members[np.argmin(((points[members] - centres[cluster]) ** 2).sum(1))]
        chosen.append((cluster, int(train_index[nearest])))
    reference_cluster = int(assignment[np.searchsorted(train_index, 0)])
    prototype_frames = [0] + [frame for cluster, frame in chosen if cluster != reference_cluster and frame != 0]
    prototype_frames = list(dict.fromkeys(prototype_frames))
    if len(prototype_frames) < n_prototypes:
        raise InputError(frames.name, f"gives only {len(prototype_frames)} distinct mouth shapes for "
                                      f"{n_prototypes} prototypes", "give a longer, more varied corpus, or lower "
                                                                    "mmm.prototypes")
    timings["kmeans_s"] = time.perf_counter() - started - timings["selection_pca_s"]

    # 3.2: prototype flows, direct or concatenated along shortest paths through the corpus.
    paths = _shortest_paths(coordinates, train, prototype_frames, neighbours, edge_power)
    needed = set(prototype_frames) | {frame for path in paths.values() for frame in path}
    images = {index: to_float_image(frame) for index, frame in frames.take(needed).items()}
    reference = images[0]
    height, width = reference.shape[:2]
    if flow_source[0].shape[:2] != (height, width):
        raise InputError("flows", f"are {flow_source[0].shape[1]}x{flow_source[0].shape[0]}, the mouth crops "
                                  f"{width}x{height}", "rebuild the flows from this mouth video",
                         stale=flow_source.paths[0] if flow_source.paths else None)
    mask = mouth_mask((width, height))
    prototype_flows, kinds, errors = [np.zeros((height, width, 2), np.float32)], ["reference"], [0.0]
    progress = Progress("mmm build: prototype flows", len(prototype_frames) - 1)
    # fetch the direct flows in frame order, so chunk files are read once each
    direct_flows = {frame: np.array(flow_source[frame], np.float32) for frame in sorted(prototype_frames[1:])}
    for frame in prototype_frames[1:]:
        direct = direct_flows[frame]
        direct_error = _warp_back_error(reference, images[frame], direct, mask)
        chain = concatenate_flows([images[node] for node in paths[frame]], method=flow_method)
        chain_error = _warp_back_error(reference, images[frame], chain, mask)
        if chain_error < direct_error:
            prototype_flows.append(chain), kinds.append("concatenated"), errors.append(chain_error)
        else:
            prototype_flows.append(direct), kinds.append("direct"), errors.append(direct_error)
        progress.update()
    progress.close()
    timings["prototype_flows_s"] = time.perf_counter() - started - sum(timings.values())

    # 3.3: PCA of the prototype flows (shape) and images (texture).
    prototype_images = np.stack([images[frame] for frame in prototype_frames]).astype(np.float32)
    prototype_flows = np.stack(prototype_flows).astype(np.float32)
    shape = _prototype_pca(prototype_flows.reshape(n_prototypes, -1), shape_components)
    texture = _prototype_pca(prototype_images.reshape(n_prototypes, -1), texture_components)
    timings["total_s"] = time.perf_counter() - started
    info = {"n_prototypes": n_prototypes, "train_frames": int(train.sum()), "corpus_frames": frames.frame_count,
            "selection_components": int(coordinates.shape[1]), "neighbours": int(neighbours),
            "edge_power": float(edge_power), "flow_method": flow_method, "seed": int(seed),
            "path_lengths": [len(paths[frame]) - 1 for frame in prototype_frames[1:]],
            "warp_back_error_grey": [round(255 * e, 3) for e in errors],
            # sorted: a set's order differs from process to process (string hashing), and so would the model's bytes
            "flow_kinds": {kind: kinds.count(kind) for kind in sorted(set(kinds))}}
    # timings go to the log, not into the model: the same corpus must give the same model bytes
    log.info(f"mmm build: {n_prototypes} prototypes from {int(train.sum())} frames, flows "
             f"{info['flow_kinds']}, {timings['total_s']:.1f} s ("
             + ", ".join(f"{name} {seconds:.1f}" for name, seconds in timings.items() if name != "total_s") + ")")
    box = np.asarray(mouth_box if mouth_box is not None else [0, 0, width, height], dtype=np.int64)
    return MorphableModel(
        prototype_frames=np.asarray(prototype_frames, np.int64), prototype_images=prototype_images,
        prototype_flows=prototype_flows, flow_kinds=np.asarray(kinds, dtype=str),
        shape_mean=shape["mean"], shape_basis=shape["basis"], shape_to_weights=shape["to_weights"],
        shape_scale=shape["scale"], texture_mean=texture["mean"], texture_basis=texture["basis"],
        texture_to_weights=texture["to_weights"], texture_scale=texture["scale"], mask=mask, mouth_box=box,
        info=info)


def _train_mask(train_frames, frame_count):
    if train_frames is None:
        return np.ones(frame_count, bool)
    train_frames = np.asarray(train_frames)
    if train_frames.dtype == bool:
        if len(train_frames) != frame_count:
            raise ValueError(f"train_frames mask has {len(train_frames)} entries for {frame_count} frames")
        return train_frames.copy()
    mask = np.zeros(frame_count, bool)
    mask[train_frames.astype(np.int64)] = True
    return mask


def _selection_features(frame):
    """Grey half-size crop, a (k,) float64 vector: cheap, and enough to tell mouth shapes apart."""
    grey = cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
    grey = np.asarray(grey, np.float32)
    if frame.dtype == np.uint8:
        grey = grey / 255.0
    half = cv2.resize(grey, (max(grey.shape[1] // 2, 1), max(grey.shape[0] // 2, 1)), interpolation=cv2.INTER_AREA)
    return half.ravel().astype(np.float64)


def _selection_coordinates(frames, train, variance, max_components):
    """PCA coordinates (T, K) of every frame, the PCA fitted on the training frames (two streamed passes)."""
    total, outer, count, block = None, None, 0, []

    def accumulate():
        nonlocal total, outer
        features = np.stack(block)
        if total is None:
            total, outer = np.zeros(features.shape[1]), np.zeros((features.shape[1], features.shape[1]))
        total += features.sum(0)
        outer += features.T @ features
        block.clear()

    progress = Progress("mmm build: selection PCA", 2 * frames.frame_count)
    for index, frame in frames:
        if train[index]:
            block.append(_selection_features(frame))
            count += 1
            if len(block) == 256:
                accumulate()
        progress.update()
    if block:
        accumulate()
    mean = total / count
    covariance = outer / count - np.outer(mean, mean)
    values, vectors = np.linalg.eigh(covariance)
    values, vectors = values[::-1].clip(0), vectors[:, ::-1]
    cumulative = np.cumsum(values) / max(values.sum(), 1e-30)
    components = int(min(max_components, np.searchsorted(cumulative, variance) + 1, len(values)))
    basis = vectors[:, :components]
    coordinates = np.zeros((frames.frame_count, components))
    for index, frame in frames:
        coordinates[index] = (_selection_features(frame) - mean) @ basis
        progress.update()
    progress.close()
    return coordinates, mean.shape


def _shortest_paths(coordinates, train, targets, neighbours, edge_power):
    """For each target frame, the frames on the cheapest path from frame 0 (a list starting at 0)."""
    nodes = np.flatnonzero(train)
    local = {int(frame): position for position, frame in enumerate(nodes)}
    points = coordinates[nodes]
    k = int(min(neighbours + 1, len(nodes)))
    distances, neighbour = cKDTree(points).query(points, k=k)
    rows = np.repeat(np.arange(len(nodes)), k - 1)
    columns = neighbour[:, 1:].ravel()
    weights = distances[:, 1:].ravel() ** edge_power
    consecutive = np.flatnonzero(np.diff(nodes) == 1)
    step = np.linalg.norm(points[consecutive + 1] - points[consecutive], axis=1) ** edge_power
    rows = np.concatenate([rows, consecutive])
    columns = np.concatenate([columns, consecutive + 1])
    weights = np.concatenate([weights, step]) + 1e-12  # zero weights would read as missing edges
    graph = coo_matrix((weights, (rows, columns)), shape=(len(nodes), len(nodes))).tocsr()
    graph = graph.maximum(graph.T)
    _, predecessors = dijkstra(graph, directed=False, indices=local[0], return_predecessors=True)
    paths = {}
    for target in targets:
        position, path = local[int(target)], []
        while position >= 0:
            path.append(int(nodes[position]))
            if position == local[0]:
                break
            position = predecessors[position]
        if path[-1] != 0:
            path = [0, int(target)]  # unreachable: fall back to the direct pair
        else:
            path = path[::-1]
        paths[int(target)] = path
    return paths


def concatenate_flows(images, method="dis_medium"):
    """Flow from the first image to the last by composing the flows between consecutive images.

    ``C_02(p) = C_01(p) + C_12(p + C_01(p))`` (``reference/algorithms.md`` 3.2), iterated along the chain.

    Parameters
    ----------
    images : sequence of (h, w, 3) images, at least one
    method : str
        Flow method for each step.

    Returns
    -------
    (h, w, 2) float32
    """
    height, width = images[0].shape[:2]
    total = np.zeros((height, width, 2), np.float32)
    for previous, current in zip(images[:-1], images[1:]):
        step = flow.flow_to_reference(previous, current, method)
        map_x, map_y = flow.sampling_maps(total)
        total = total + cv2.remap(step, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return total


def _warp_back_error(reference, frame, flow_field, mask):
    """Mean absolute difference (0..1) in the mask between the reference and the frame warped back."""
    warped = flow.warp_back(frame, flow_field)
    return float(np.abs(warped - reference)[mask].mean())


def _prototype_pca(rows, components):
    """PCA of N prototype vectors (rows) with the linear map from coordinates to prototype weights (3.3)."""
    count = len(rows)
    rows = rows.astype(np.float64)
    mean = rows.mean(0)
    centred = rows - mean
    # The N x N Gram matrix is small; its eigenvectors give V and S of the centred data's SVD.
    gram = centred @ centred.T
    values, vectors = np.linalg.eigh(gram)
    values, vectors = values[::-1], vectors[:, ::-1]
    keep = int(np.sum(values > values[0] * 1e-10)) if values[0] > 0 else 0
    keep = min(keep, count - 1)
    if components is not None:
        keep = min(keep, int(components))
    singular = np.sqrt(values[:keep])
    vectors = vectors[:, :keep]
    basis = (centred.T @ vectors) / singular
    to_weights = (np.eye(count) - 1.0 / count) @ vectors / singular
    return {"mean": mean.astype(np.float32), "basis": basis.astype(np.float32), "to_weights": to_weights,
            "scale": singular / np.sqrt(count)}


# ---------------------------------------------------------------------------------------------------------
# Synthesis


# ---------------------------------------------------------------------------------------------------------
# Analysis


