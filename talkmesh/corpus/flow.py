"""Dense optical flow from a reference image to other frames, and warping frames back by it.

Convention (``reference/algorithms.md`` section 1): a flow ``C`` from the reference to a frame lives on the
reference's pixel grid, ``reference(p) ≈ frame(p + C(p))``; ``C[..., 0]`` is x, ``C[..., 1]`` is y, in pixels.

Methods at 320x240 on 2 cores, unloaded (``reference/stack-notes.md`` section 4; endpoint error on a known
smooth warp; ``benchmarks/stabilize_flow.py`` re-measures them):

========== ======== ============ ===========================================================
method      ms/frame EPE px       call
========== ======== ============ ===========================================================
dis_ultrafast ~0.8   ~0.24        ``cv2.DISOpticalFlow_create(PRESET_ULTRAFAST)``
dis_fast      ~1.3   ~0.17        ``PRESET_FAST``
dis_medium    ~6.7   ~0.07        ``PRESET_MEDIUM`` (the default)
farneback     ~12    ~0.07        ``cv2.calcOpticalFlowFarneback(..., 0.5, 3, 15, 3, 5, 1.2, 0)``
deepflow      ~126   ~0.04        ``cv2.optflow.createOptFlow_DeepFlow()``
========== ======== ============ ===========================================================

``dis_medium`` is the default: Farneback's accuracy at half its cost, and fast enough for the corpus at
interactive rates; ``deepflow`` is twice as accurate at 20x the cost, for when the MMM wants it.
"""
import threading

import cv2
import numpy as np

METHODS = ("dis_ultrafast", "dis_fast", "dis_medium", "farneback", "deepflow")
_DIS_PRESETS = {"dis_ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
                "dis_fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
                "dis_medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}
_engines = threading.local()  # OpenCV flow objects keep state: one set per thread


def to_gray_u8(image):
    """8-bit grayscale view of an image, as the flow methods need.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8 (BGR), or float in [0, 1]

    Returns
    -------
    (H, W) uint8
    """
    image = np.asarray(image)
    if image.ndim == 3:
        if image.dtype != np.uint8:
            image = np.clip(image * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(f"an image must be (H, W) or (H, W, 3), got shape {image.shape}")
    if image.dtype == np.uint8:
        return image
    return np.clip(np.asarray(image, dtype=np.float32) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def flow_to_reference(reference, frame, method="dis_medium"):
    """Dense flow from the reference image to a frame, on the reference's grid.

    Parameters
    ----------
    reference, frame : (H, W) or (H, W, 3) uint8, or float in [0, 1]
        Same size. Colour (BGR) images are converted to grayscale.
    method : str
        One of `METHODS`.

    Returns
    -------
    (H, W, 2) float32
        ``C`` with ``reference(p) ≈ frame(p + C(p))``.
    """
    # Contiguous copies when needed: the OpenCV flow methods reject strided views such as crops.
    reference, frame = np.ascontiguousarray(to_gray_u8(reference)), np.ascontiguousarray(to_gray_u8(frame))
    if reference.shape != frame.shape:
        raise ValueError(f"reference {reference.shape} and frame {frame.shape} differ in size")
    if method in _DIS_PRESETS or method == "deepflow":
        return _engine(method).calc(reference, frame, None)
    if method == "farneback":
        return cv2.calcOpticalFlowFarneback(reference, frame, None, 0.5, 3, 15, 3, 5, 1.2, 0)
    raise ValueError(f"unknown flow method {method!r}; choose one of {', '.join(METHODS)}")


def flows_to_reference(reference, frames, method="dis_medium"):
    """Flow from the reference to each frame of a stream, one at a time (bounded memory).

    Parameters
    ----------
    reference : (H, W) or (H, W, 3) image
    frames : iterable of images of the reference's size
    method : str
        One of `METHODS`.

    Yields
    ------
    (H, W, 2) float32
    """
    reference = to_gray_u8(reference)
    for frame in frames:
        yield flow_to_reference(reference, frame, method)


def warp_back(frame, flow, interpolation=cv2.INTER_LINEAR):
    """Sample a frame along a flow: ``out(p) = frame(p + flow(p))``, which should look like the reference.

    Parameters
    ----------
    frame : (H, W) or (H, W, c) image, any dtype OpenCV remaps
    flow : (H, W, 2) float
        Flow from the reference to ``frame`` (same size).
    interpolation : int
        ``cv2.INTER_LINEAR`` or ``cv2.INTER_CUBIC``.

    Returns
    -------
    image of ``frame``'s dtype and channel count, on the reference's grid
        Samples outside ``frame`` repeat its border.
    """
    map_x, map_y = sampling_maps(flow)
    return cv2.remap(frame, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)


def sampling_maps(flow):
    """Absolute sampling coordinates ``p + flow(p)`` for `cv2.remap`.

    Parameters
    ----------
    flow : (H, W, 2) float

    Returns
    -------
    map_x, map_y : (H, W) float32
    """
    flow = np.asarray(flow, dtype=np.float32)
    if flow.ndim != 3 or flow.shape[2] != 2:
        raise ValueError(f"a flow must be (H, W, 2), got shape {flow.shape}")
    height, width = flow.shape[:2]
    grid_x = np.arange(width, dtype=np.float32)[None, :]
    grid_y = np.arange(height, dtype=np.float32)[:, None]
    return flow[..., 0] + grid_x, flow[..., 1] + grid_y


def warp_back_residual(reference, frame, flow, mask=None):
    """Mean absolute difference between the reference and the frame warped back by the flow.

    Parameters
    ----------
    reference, frame : (H, W) or (H, W, 3) images of one size
        Compared in grayscale, in the 0..255 scale of `to_gray_u8`.
    flow : (H, W, 2) float
        Flow from ``reference`` to ``frame``.
    mask : (H, W) bool, optional
        Pixels to compare; all when omitted.

    Returns
    -------
    float
        Mean absolute error in grey levels (0..255).
    """
    reference = to_gray_u8(reference).astype(np.float32)
    warped = warp_back(to_gray_u8(frame), flow).astype(np.float32)
    difference = np.abs(warped - reference)
    if mask is None:
        return float(difference.mean())
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        raise ValueError("the mask selects no pixels")
    return float(difference[mask].mean())


def frame_chunks(frame_count, chunk_size):
    """Split frames ``0 .. frame_count - 1`` into consecutive ranges for chunked jobs.

    Parameters
    ----------
    frame_count : int
    chunk_size : int
        Frames per chunk; the last chunk may be shorter.

    Returns
    -------
    list of (start, stop)
        Half-open ranges covering every frame once, in order.

    Examples
    --------
    >>> frame_chunks(10, 4)
    [(0, 4), (4, 8), (8, 10)]
    """
    frame_count, chunk_size = int(frame_count), int(chunk_size)
    if frame_count < 0 or chunk_size < 1:
        raise ValueError(f"need frame_count >= 0 and chunk_size >= 1, got {frame_count}, {chunk_size}")
    return [(start, min(start + chunk_size, frame_count)) for start in range(0, frame_count, chunk_size)]


def _engine(method):
    """One flow object per method and thread, reused: creating one costs more than a small image's flow."""
    engines = _engines.__dict__
    if method not in engines:
        if method in _DIS_PRESETS:
            engines[method] = cv2.DISOpticalFlow_create(_DIS_PRESETS[method])
        else:
            engines[method] = cv2.optflow.createOptFlow_DeepFlow()
    return engines[method]
