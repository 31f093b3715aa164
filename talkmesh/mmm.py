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
import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from talkmesh import flow as flowlib
from talkmesh.errors import InputError
from talkmesh.io import exr
from talkmesh.io.records import read_npz, write_npz
from talkmesh.io.video import VideoReader
from talkmesh.progress import Progress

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
    # every member read whole, so its CRC is checked: a damaged model names the rule that rebuilds it
    archive = read_npz(path, "rerun the mmm_build rule: snakemake --forcerun mmm_build")
    missing = [name for name in names + ["info_json"] if name not in archive]
    if missing:
        raise InputError(path, f"is not an MMM model (missing {', '.join(missing)})",
                         "rerun the mmm_build rule to write it")
    values = {name: archive[name] for name in names}
    info = json.loads(str(archive["info_json"]))
    if info.get("format") != MODEL_FORMAT:
        raise InputError(path, f"has model format {info.get('format')!r}, this code reads {MODEL_FORMAT!r}",
                         "rerun the mmm_build rule")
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


class FrameSource:
    """Mouth crops of a corpus, re-readable: a video path or reader, or an in-memory ``(T, h, w, 3)`` array."""

    def __init__(self, frames):
        if isinstance(frames, (str, Path)):
            frames = VideoReader(frames)
        if isinstance(frames, VideoReader):
            self.reader, self.array = frames, None
            self.frame_count = frames.frame_count
            self.name = str(frames.path)
        else:
            array = np.asarray(frames)
            if array.ndim != 4 or array.shape[3] != 3:
                raise InputError("mouth frames", f"have shape {array.shape}, expected (T, h, w, 3)",
                                 "pass the mouth video (results/corpus/mouth.mkv) or a (T, h, w, 3) array")
            self.reader, self.array = None, array
            self.frame_count = len(array)
            self.name = "mouth frames"

    def __iter__(self):
        """Yield ``(index, (h, w, 3) uint8 or float frame)`` in order."""
        if self.array is not None:
            yield from enumerate(self.array)
            return
        for index, _, frame in self.reader:
            yield index, frame

    def take(self, indices):
        """``{index: frame}`` of the given frames, in one pass."""
        wanted = set(int(i) for i in indices)
        found = {}
        if not wanted:
            return found
        last = max(wanted)
        for index, frame in self:
            if index in wanted:
                found[index] = frame
            if index >= last:
                break
        return found


class FlowSource:
    """Corpus flows, streamed: an in-memory ``(T, h, w, 2)`` array or the flow stage's chunk files."""

    def __init__(self, flows):
        if isinstance(flows, (str, Path)):
            flows = [flows]
        if isinstance(flows, np.ndarray):
            if flows.ndim != 4 or flows.shape[3] != 2:
                raise InputError("flows", f"have shape {flows.shape}, expected (T, h, w, 2)",
                                 "pass the flow chunk files or a (T, h, w, 2) array")
            self.array, self.paths = flows, None
            self.starts = np.array([0])
            self.frame_count = len(flows)
        else:
            self.array, self.paths = None, [Path(p) for p in flows]
            starts, count = [], 0
            for path in self.paths:
                attributes = exr.read_attributes(path, producer="rerun the flow rule: snakemake --forcerun flow")
                starts.append(int(attributes["chunk_start"]))
                count = max(count, int(attributes["chunk_start"]) + int(attributes["chunk_frames"]))
            order = np.argsort(starts)
            self.paths = [self.paths[i] for i in order]
            self.starts = np.asarray(starts)[order]
            self.frame_count = count
        self._cached = (None, None)

    def chunks(self):
        """Yield ``(start_frame, (n, h, w, 2) float32)`` in frame order."""
        if self.array is not None:
            yield 0, self.array
            return
        for number in range(len(self.paths)):
            yield int(self.starts[number]), self._chunk(number)

    def __iter__(self):
        for start, flows in self.chunks():
            for offset in range(len(flows)):
                yield start + offset, flows[offset]

    def __getitem__(self, index):
        index = int(index)
        if self.array is not None:
            return self.array[index]
        number = int(np.searchsorted(self.starts, index, side="right") - 1)
        flows = self._chunk(number)
        return flows[index - self.starts[number]]

    def _chunk(self, number):
        if self._cached[0] != number:
            frames, flows = exr.read_flow_chunk(self.paths[number], producer="rerun the flow rule: snakemake --forcerun flow")
            self._cached = (number, flows)
        return self._cached[1]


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
        Flow method (`talkmesh.flow.METHODS`) for the frame-to-frame steps of concatenated flows.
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
                                      f"{flow_source.frame_count}", "rerun the flow rule on this mouth video")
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
                                  f"{width}x{height}", "rerun the flow rule on this mouth video")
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
        step = flowlib.flow_to_reference(previous, current, method)
        map_x, map_y = flowlib.sampling_maps(total)
        total = total + cv2.remap(step, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return total


def _warp_back_error(reference, frame, flow_field, mask):
    """Mean absolute difference (0..1) in the mask between the reference and the frame warped back."""
    warped = flowlib.warp_back(frame, flow_field)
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


@numba.njit(cache=True, fastmath=True)
def _bilinear(field, x, y, channel):
    height, width = field.shape[0], field.shape[1]
    x = min(max(x, 0.0), width - 1.0)
    y = min(max(y, 0.0), height - 1.0)
    x0 = min(int(x), width - 2) if width > 1 else 0
    y0 = min(int(y), height - 2) if height > 1 else 0
    fx, fy = x - x0, y - y0
    x1, y1 = min(x0 + 1, width - 1), min(y0 + 1, height - 1)
    return ((1 - fy) * ((1 - fx) * field[y0, x0, channel] + fx * field[y0, x1, channel])
            + fy * ((1 - fx) * field[y1, x0, channel] + fx * field[y1, x1, channel]))


@numba.njit(cache=True, fastmath=True)
def _rasterized_inverse(flow_field, inverse, covered):
    """Start values of ``B``: the map ``p -> p + C(p)`` drawn triangle by triangle, each pixel it covers given
    the point of the reference cell it comes from (barycentric, so exact for a piecewise linear map).

    Where the lips part, a reference cell a pixel tall spreads over the whole mouth opening, and the Newton
    steps from ``s - C(s)`` land on the wrong lip (the map there is far from the identity): drawing the
    triangles finds every covered pixel's cell directly. Triangles the map turns over (folds) are skipped.
    Fills ``inverse`` (h, w, 2) and ``covered`` (h, w) bool where some triangle covers the pixel.
    """
    height, width = flow_field.shape[0], flow_field.shape[1]
    for y in range(height - 1):
        for x in range(width - 1):
            for triangle in range(2):
                if triangle == 0:
                    ax, ay, bx, by, cx, cy = x, y, x + 1, y, x, y + 1
                else:
                    ax, ay, bx, by, cx, cy = x + 1, y, x + 1, y + 1, x, y + 1
                # where the corners go; the triangles above are counter-clockwise in image axes (area > 0)
                qax, qay = ax + flow_field[ay, ax, 0], ay + flow_field[ay, ax, 1]
                qbx, qby = bx + flow_field[by, bx, 0], by + flow_field[by, bx, 1]
                qcx, qcy = cx + flow_field[cy, cx, 0], cy + flow_field[cy, cx, 1]
                area = (qbx - qax) * (qcy - qay) - (qcx - qax) * (qby - qay)
                if area <= 1e-9:
                    continue  # folded or collapsed
                x0 = max(int(np.ceil(min(qax, qbx, qcx))), 0)
                x1 = min(int(np.floor(max(qax, qbx, qcx))), width - 1)
                y0 = max(int(np.ceil(min(qay, qby, qcy))), 0)
                y1 = min(int(np.floor(max(qay, qby, qcy))), height - 1)
                for sy in range(y0, y1 + 1):
                    for sx in range(x0, x1 + 1):
                        # barycentric coordinates of (sx, sy) in the mapped triangle
                        wb = ((sx - qax) * (qcy - qay) - (qcx - qax) * (sy - qay)) / area
                        wc = ((qbx - qax) * (sy - qay) - (sx - qax) * (qby - qay)) / area
                        wa = 1.0 - wb - wc
                        if wa < -1e-6 or wb < -1e-6 or wc < -1e-6:
                            continue
                        inverse[sy, sx, 0] = wa * ax + wb * bx + wc * cx - sx
                        inverse[sy, sx, 1] = wa * ay + wb * by + wc * cy - sy
                        covered[sy, sx] = True


@numba.njit(cache=True, fastmath=True)
def _invert_flow(flow_field, iterations):
    """``B`` with ``s = p + C(p)`` for ``p = s + B(s)``, by damped Newton steps on ``p + C(p) - s = 0``.

    Newton rather than the plain fixed point ``B(s) = -C(s + B(s))``: the mouth's flows expand by up to 3-4x
    where the lips part (``dC/dy`` > 1), where the fixed point diverges although the map is invertible. The
    steps start from `_rasterized_inverse` where it covers the pixel (inside an open mouth a start at
    ``s - C(s)`` converges to a point on the lips, up to 12 px off, and the lips' colour fills the opening),
    else from ``s - C(s)``; the start is kept if the steps do not improve on it.
    """
    height, width = flow_field.shape[0], flow_field.shape[1]
    inverse = np.empty_like(flow_field)
    covered = np.zeros((height, width), np.bool_)
    start = np.zeros_like(flow_field)
    _rasterized_inverse(flow_field, start, covered)
    step_size = 0.5
    for y in range(height):
        for x in range(width):
            if covered[y, x]:
                px, py = x + start[y, x, 0], y + start[y, x, 1]
            else:
                px = x - _bilinear(flow_field, x, y, 0)
                py = y - _bilinear(flow_field, x, y, 1)
            best_x, best_y, best = px, py, 1e30
            for _ in range(iterations + 1):
                rx = px + _bilinear(flow_field, px, py, 0) - x
                ry = py + _bilinear(flow_field, px, py, 1) - y
                residual = rx * rx + ry * ry
                if residual < best:
                    best_x, best_y, best = px, py, residual
                if residual < 1e-6:
                    break
                a = 1 + (_bilinear(flow_field, px + step_size, py, 0)
                         - _bilinear(flow_field, px - step_size, py, 0)) / (2 * step_size)
                b = (_bilinear(flow_field, px, py + step_size, 0)
                     - _bilinear(flow_field, px, py - step_size, 0)) / (2 * step_size)
                c = (_bilinear(flow_field, px + step_size, py, 1)
                     - _bilinear(flow_field, px - step_size, py, 1)) / (2 * step_size)
                d = 1 + (_bilinear(flow_field, px, py + step_size, 1)
                         - _bilinear(flow_field, px, py - step_size, 1)) / (2 * step_size)
                determinant = a * d - b * c
                if determinant > 0.05:
                    dx = (d * rx - b * ry) / determinant
                    dy = (-c * rx + a * ry) / determinant
                else:  # folded or degenerate here: fall back to a fixed-point step
                    dx, dy = rx, ry
                px = min(max(px - dx, -1.0), width + 0.0)
                py = min(max(py - dy, -1.0), height + 0.0)
            inverse[y, x, 0] = best_x - x
            inverse[y, x, 1] = best_y - y
    return inverse


@numba.njit(cache=True, fastmath=True, inline="always")
def _corner(size, coordinate):
    """Clamped bilinear cell of a coordinate on an axis of ``size`` samples: (lower index, fraction)."""
    coordinate = min(max(coordinate, 0.0), size - 1.0)
    lower = min(int(coordinate), max(size - 2, 0))
    return lower, coordinate - lower


@numba.njit(cache=True, fastmath=True, inline="always")
def _bilinear_sample(field, i, channel, x0, y0, wide, tall, w00, w01, w10, w11):
    """Bilinear value of prototype ``i``'s ``channel`` of a pixel-major field (h, w, N, c) at a cell's weights."""
    return (w00 * field[y0, x0, i, channel] + w01 * field[y0, x0 + wide, i, channel]
            + w10 * field[y0 + tall, x0, i, channel] + w11 * field[y0 + tall, x0 + wide, i, channel])


@numba.njit(cache=True, fastmath=True, parallel=True)
def _warp_and_blend(inverse, flows, images, weights, out):
    """``out(s) = sum_i w_i I_i(p + C_i(p))`` with ``p = s + B(s)``: every prototype warped, blended.

    ``flows`` (h, w, N, 2) float32 and ``images`` (h, w, N, 3) uint8 are pixel-major, so that the N samples
    of one output pixel are near one another in memory (3x faster than prototype-major here); ``weights``
    (N,) already include the 1/255 of the uint8 images.
    """
    height, width, count = out.shape[0], out.shape[1], flows.shape[2]
    wide, tall = min(1, width - 1), min(1, height - 1)
    for y in numba.prange(height):
        for x in range(width):
            px, py = x + inverse[y, x, 0], y + inverse[y, x, 1]
            x0, fx = _corner(width, px)
            y0, fy = _corner(height, py)
            w00, w01, w10, w11 = (1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy
            r, g, b = 0.0, 0.0, 0.0
            for i in range(count):
                weight = weights[i]
                if weight == 0.0:
                    continue
                qx = px + _bilinear_sample(flows, i, 0, x0, y0, wide, tall, w00, w01, w10, w11)
                qy = py + _bilinear_sample(flows, i, 1, x0, y0, wide, tall, w00, w01, w10, w11)
                u0, gx = _corner(width, qx)
                v0, gy = _corner(height, qy)
                a00, a01 = weight * (1 - gx) * (1 - gy), weight * gx * (1 - gy)
                a10, a11 = weight * (1 - gx) * gy, weight * gx * gy
                r += (a00 * images[v0, u0, i, 0] + a01 * images[v0, u0 + wide, i, 0]
                      + a10 * images[v0 + tall, u0, i, 0] + a11 * images[v0 + tall, u0 + wide, i, 0])
                g += (a00 * images[v0, u0, i, 1] + a01 * images[v0, u0 + wide, i, 1]
                      + a10 * images[v0 + tall, u0, i, 1] + a11 * images[v0 + tall, u0 + wide, i, 1])
                b += (a00 * images[v0, u0, i, 2] + a01 * images[v0, u0 + wide, i, 2]
                      + a10 * images[v0 + tall, u0, i, 2] + a11 * images[v0 + tall, u0 + wide, i, 2])
            out[y, x, 0] = r
            out[y, x, 1] = g
            out[y, x, 2] = b


@numba.njit(cache=True, fastmath=True)
def _warp_each(inverse, flows, images, out):
    """``out[s, c, i] = I_i(p + C_i(p))[c] / 255`` with ``p = s + B(s)``: every prototype, pixel-major.

    Serial: the analysis runs in parallel over frame chunks instead (many short parallel regions per frame
    stall on a shared machine, and compile slowly).

    ``out`` is (h, w, 3, N) float32, so that rows of pixels are the analysis's design matrix as they stand.
    """
    height, width, count = out.shape[0], out.shape[1], out.shape[3]
    wide, tall = min(1, width - 1), min(1, height - 1)
    scale = np.float32(1.0 / 255.0)
    for y in range(height):
        for x in range(width):
            px, py = x + inverse[y, x, 0], y + inverse[y, x, 1]
            x0, fx = _corner(width, px)
            y0, fy = _corner(height, py)
            w00, w01, w10, w11 = (1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy
            for i in range(count):
                qx = px + _bilinear_sample(flows, i, 0, x0, y0, wide, tall, w00, w01, w10, w11)
                qy = py + _bilinear_sample(flows, i, 1, x0, y0, wide, tall, w00, w01, w10, w11)
                u0, gx = _corner(width, qx)
                v0, gy = _corner(height, qy)
                a00, a01 = scale * (1 - gx) * (1 - gy), scale * gx * (1 - gy)
                a10, a11 = scale * (1 - gx) * gy, scale * gx * gy
                for channel in range(3):
                    out[y, x, channel, i] = (a00 * images[v0, u0, i, channel]
                                             + a01 * images[v0, u0 + wide, i, channel]
                                             + a10 * images[v0 + tall, u0, i, channel]
                                             + a11 * images[v0 + tall, u0 + wide, i, channel])


def _synthesis_arrays(model):
    """Pixel-major flows (h, w, N, 2) float32 and uint8 images (h, w, N, 3), made once per model."""
    cache = model.__dict__.get("_synthesis_cache")
    if cache is None:
        flows = np.ascontiguousarray(model.prototype_flows.transpose(1, 2, 0, 3), dtype=np.float32)
        images = np.ascontiguousarray(to_uint8_image(model.prototype_images).transpose(1, 2, 0, 3))
        cache = model.__dict__["_synthesis_cache"] = (flows, images)
    return cache


def synthetic_flow(model, alpha):
    """``C^s`` (h, w, 2) float32 on the reference grid for shape coordinates ``alpha`` (Ks,)."""
    width, height = model.size
    alpha = np.asarray(alpha, np.float32)
    return (model.shape_mean + model.shape_basis @ alpha).reshape(height, width, 2)


def synthesize(model, alpha, beta, method="backward", inverse_iterations=10, weight_threshold=0.0):
    """A mouth crop from shape and texture coordinates: every prototype warped to the synthetic shape, blended.

    Parameters
    ----------
    model : MorphableModel
    alpha : (Ks,) float
        Shape coordinates.
    beta : (Kt,) float
        Texture coordinates.
    method : {"backward", "forward"}
        ``"backward"`` (default, fast): the synthetic flow inverted once by fixed-point iteration, then each
        prototype sampled along ``p -> p + C_i(p)``; no holes arise. ``"forward"``: the literal re-oriented
        flows ``D_i = W(C^s - C_i, C_i)`` and prototypes ``W(I_i, D_i)`` by bilinear splatting, with hole
        filling; about 10x slower, differs only where warps fold.
    inverse_iterations : int
        Fixed-point iterations of the flow inversion (backward method).
    weight_threshold : float
        Prototypes whose |blending weight| is at most this are skipped (0 keeps every non-zero one).

    Returns
    -------
    (h, w, 3) float32
        BGR in [0, 1] (not clipped: blending weights may be negative).
    """
    flow_field = synthetic_flow(model, alpha)
    weights = model.texture_weights(beta)
    if method == "forward":
        return _synthesize_forward(model, flow_field, weights)
    if method != "backward":
        raise ValueError(f"unknown synthesis method {method!r}; use 'backward' or 'forward'")
    inverse = _invert_flow(flow_field, int(inverse_iterations))
    weights = np.where(np.abs(weights) > weight_threshold, weights / 255.0, 0.0).astype(np.float32)
    flows, images = _synthesis_arrays(model)
    out = np.empty(model.prototype_images.shape[1:], np.float32)
    _warp_and_blend(inverse, flows, images, weights, out)
    return out


def synthesize_sequence(model, parameters, method="backward", task="mmm synthesis"):
    """Mouth crops of a parameter trajectory.

    Parameters
    ----------
    parameters : (T, Ks + Kt) float

    Yields
    ------
    (h, w, 3) float32
    """
    parameters = np.asarray(parameters, np.float64)
    progress = Progress(task, len(parameters))
    for row in parameters:
        alpha, beta = model.split(row)
        yield synthesize(model, alpha, beta, method=method)
        progress.update()
    progress.close()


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


def _splat(values, displacement, weight_out=None):
    """Forward warp by bilinear splatting: the value at q moves to ``q + D(q)``. Returns (sum, weight)."""
    height, width = displacement.shape[:2]
    grid_y, grid_x = np.mgrid[0:height, 0:width].astype(np.float32)
    tx, ty = (grid_x + displacement[..., 0]).ravel(), (grid_y + displacement[..., 1]).ravel()
    x0, y0 = np.floor(tx).astype(np.int64), np.floor(ty).astype(np.int64)
    fx, fy = tx - x0, ty - y0
    channels = values.reshape(height * width, -1)
    total = np.zeros((height * width, channels.shape[1]))
    weight = np.zeros(height * width)
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xs, ys = x0 + dx, y0 + dy
        inside = (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)
        index = (ys * width + xs)[inside]
        weight += np.bincount(index, w[inside], height * width)
        for c in range(channels.shape[1]):
            total[:, c] += np.bincount(index, w[inside] * channels[inside, c], height * width)
    return total.reshape(height, width, -1), weight.reshape(height, width)


def _fill_holes(total, weight, threshold=1e-3):
    """Normalize splatted values and fill empty pixels by normalized convolution over a pyramid of blurs."""
    filled = total / np.maximum(weight, threshold)[..., None]
    known = weight > threshold
    if known.all():
        return filled
    value, confidence = total.copy(), weight.copy()
    sigma = 1.0
    result = filled.copy()
    missing = ~known
    while missing.any() and sigma < max(weight.shape):
        blurred_value = np.stack([cv2.GaussianBlur(value[..., c], (0, 0), sigma) for c in range(value.shape[2])], -1)
        blurred_weight = cv2.GaussianBlur(confidence, (0, 0), sigma)
        reached = missing & (blurred_weight > threshold)
        result[reached] = blurred_value[reached] / blurred_weight[reached][:, None]
        missing &= ~reached
        sigma *= 2
    return result


def _synthesize_forward(model, flow_field, weights):
    out = np.zeros(model.prototype_images.shape[1:], np.float64)
    for i in np.flatnonzero(weights != 0):
        prototype_flow = model.prototype_flows[i]
        total, weight = _splat(flow_field - prototype_flow, prototype_flow)
        reoriented = _fill_holes(total, weight).astype(np.float32)
        total, weight = _splat(model.prototype_images[i], reoriented)
        out += weights[i] * _fill_holes(total, weight)
    return out.astype(np.float32)


# ---------------------------------------------------------------------------------------------------------
# Analysis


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
        map_x, map_y = flowlib.sampling_maps(inverse)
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
