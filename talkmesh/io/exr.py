"""OpenEXR optical-flow fields: one flow per file, or one chunk of frames per multi-part file.

A flow ``C`` of shape ``(H, W, 2)`` float32 is stored as two FLOAT channels ``u`` (x, pixels) and ``v``
(y, pixels) with lossless ZSTD compression (ZIP is also available). It lives on the reference image's
grid, ``ref(p) ≈ frame(p + C(p))`` (``talkmesh.corpus.flow``).

Chunk format
------------
The flow rule runs one Snakemake job per frame range (``talkmesh.corpus.flow.frame_chunks``); each job writes one
**multi-part EXR** holding its frames, one part per frame, named ``frame000123``. Every part carries the
integer attributes ``frame`` (its frame index), ``chunk_start`` and ``chunk_frames``. One file per job keeps
the job's output a single atomic artifact (a killed job leaves nothing under the final name, no half-filled
folder), keeps the file count low for long corpora, and a reader can still pick out one part.

Integrity
---------
The OpenEXR library reads some damaged files without an error: zeroed bytes inside an uncompressed chunk
come back as wrong pixels, and a truncated multi-part file silently loses its last parts. So every part
written here carries a CRC-32 of its pixels (attribute ``talkmesh_crc32``), checked on read, and chunk files
are checked for the frame count they declare. Files without the attribute (written elsewhere) are read
without the check.

Pitfalls of the ``OpenEXR`` 3.5 module handled here: strided arrays are written silently wrong (so channels
are made contiguous), header and channel dicts empty when the ``with`` block exits (so everything is copied
inside it), and float64 is rejected (so flows are cast to float32).
"""
import logging
import zlib
from pathlib import Path

import numpy as np
import OpenEXR

from talkmesh.core.errors import InputError
from talkmesh.io import exr
from talkmesh.io.atomic import atomic_path

log = logging.getLogger("talkmesh")

COMPRESSIONS = {"zstd": OpenEXR.ZSTD_COMPRESSION, "zip": OpenEXR.ZIP_COMPRESSION}
# what to do about a bad chunk file of the corpus flows
FLOW_FIX = "rebuild the flow chunks from the mouth video"
_EXR_MAGIC = b"\x76\x2f\x31\x01"
_CHECKSUM = "talkmesh_crc32"
_CHUNK_KEYS = ("frame", "chunk_start", "chunk_frames")
# Attributes the OpenEXR library itself writes; they are not returned as user attributes.
_STANDARD_KEYS = {"channels", "compression", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
                  "screenWindowCenter", "screenWindowWidth", "type", "name", "chunkCount", "version", "tiles"}


def write_flow(path, flow, attributes=None, compression="zstd"):
    """Write one flow field as a single-part EXR, atomically.

    Parameters
    ----------
    path : str or Path
    flow : (H, W, 2) float
        Displacement in pixels, ``flow[..., 0]`` along x, ``flow[..., 1]`` along y; stored as float32.
    attributes : dict of str to (str, int or float), optional
        Extra header attributes (for example ``{"frame": 7, "method": "dis_medium"}``).
    compression : {"zstd", "zip"}
        Lossless compression of the pixel data.
    """
    part = _flow_part(flow, attributes, compression, name=None)
    with atomic_path(path) as temporary, OpenEXR.File(part.header, part.channels) as exr:
        exr.write(str(temporary))


def read_flow(path, producer=None):
    """Read a flow field written by `write_flow`.

    Parameters
    ----------
    path : str or Path
    producer : str, optional
        What to do when the file is bad, for the error message, for example ``"rebuild the flows"``; the
        error marks the file stale (`InputError.stale`), so the workflow layer adds the rule to rerun.

    Returns
    -------
    (H, W, 2) float32

    Raises
    ------
    InputError
        If the file is missing, not an EXR, truncated, corrupt or has no ``u``/``v`` channels.
    """
    parts = _read_parts(path, producer)
    if len(parts) != 1:
        raise _bad_file(path, f"holds {len(parts)} parts, a single flow field has one; it is a chunk file, "
                        "read it with read_flow_chunk", producer)
    flow, _ = parts[0]
    return flow


def read_attributes(path, producer=None):
    """User attributes of a flow file (of its first part for a chunk file).

    Parameters
    ----------
    path : str or Path
    producer : str, optional
        As for `read_flow`.

    Returns
    -------
    dict
        The attributes given to the writer, plus ``frame``, ``chunk_start``, ``chunk_frames`` for chunk files.
    """
    _, attributes = _read_parts(path, producer)[0]
    return attributes


def write_flow_chunk(path, flows, start_frame, attributes=None, compression="zstd"):
    """Write the flows of consecutive frames as one multi-part EXR, atomically.

    Parameters
    ----------
    path : str or Path
    flows : (n, H, W, 2) float or sequence of n (H, W, 2) float arrays
        Flows of frames ``start_frame .. start_frame + n - 1``; all of one size; n >= 1.
    start_frame : int
        Index of the first frame in the whole video.
    attributes : dict, optional
        Extra attributes written into every part.
    compression : {"zstd", "zip"}
    """
    flows = list(flows)
    if not flows:
        raise ValueError(f"{path}: a flow chunk needs at least one frame")
    start_frame = int(start_frame)
    parts = []
    for offset, flow in enumerate(flows):
        frame = start_frame + offset
        chunk_attributes = dict(attributes or {}, frame=frame, chunk_start=start_frame, chunk_frames=len(flows))
        parts.append(_flow_part(flow, chunk_attributes, compression, name=f"frame{frame:06d}"))
    shapes = {part.channels["u"].shape for part in parts}
    if len(shapes) != 1:
        raise ValueError(f"{path}: flows of one chunk must share one size, got {sorted(shapes)}")
    with atomic_path(path) as temporary, OpenEXR.File([part.to_openexr() for part in parts]) as exr:
        exr.write(str(temporary))


def read_flow_chunk(path, producer=None):
    """Read a chunk file written by `write_flow_chunk`.

    Parameters
    ----------
    path : str or Path
    producer : str, optional
        As for `read_flow`.

    Returns
    -------
    frames : (n,) int64
        Frame index of each flow, consecutive.
    flows : (n, H, W, 2) float32
    """
    parts = _read_parts(path, producer)
    frames = []
    for _, attributes in parts:
        if any(not isinstance(attributes.get(key), int) for key in _CHUNK_KEYS):
            raise _bad_file(path, "is a flow file but not a chunk file (no frame/chunk_start/chunk_frames "
                            "attributes)", producer)
        frames.append(attributes["frame"])
    first = parts[0][1]
    expected = list(range(first["chunk_start"], first["chunk_start"] + first["chunk_frames"]))
    if frames != expected:
        raise _bad_file(path, f"declares frames {expected[0]}..{expected[-1]} but holds {len(frames)} parts "
                        f"({frames[:3]}...); the file is truncated or damaged", producer)
    shapes = {flow.shape for flow, _ in parts}
    if len(shapes) != 1:
        raise _bad_file(path, f"holds flows of different sizes {sorted(shapes)}", producer)
    return np.asarray(frames, dtype=np.int64), np.stack([flow for flow, _ in parts])


class _Part:
    """Header and channels of one EXR part, ready for ``OpenEXR.Part`` or ``OpenEXR.File``."""

    def __init__(self, header, channels, name):
        self.header, self.channels, self.name = header, channels, name

    def to_openexr(self):
        return OpenEXR.Part(self.header, self.channels, name=self.name)


def _flow_part(flow, attributes, compression, name):
    flow = np.asarray(flow)
    if flow.ndim != 3 or flow.shape[2] != 2 or flow.shape[0] == 0 or flow.shape[1] == 0:
        raise ValueError(f"a flow field must be (H, W, 2), got shape {flow.shape}")
    if compression not in COMPRESSIONS:
        raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {compression!r}")
    # Contiguous copies: the OpenEXR module writes strided views as the raw interleaved buffer.
    u = np.ascontiguousarray(flow[..., 0], dtype=np.float32)
    v = np.ascontiguousarray(flow[..., 1], dtype=np.float32)
    attributes = dict(attributes or {})
    reserved = (_STANDARD_KEYS | {_CHECKSUM}) & attributes.keys()
    if reserved:
        raise ValueError(f"attribute names {sorted(reserved)} are reserved")
    header = {"compression": COMPRESSIONS[compression], "type": OpenEXR.scanlineimage,
              "flow_units": "pixels", **attributes, _CHECKSUM: _checksum(u, v)}
    return _Part(header, {"u": u, "v": v}, name)


def _checksum(u, v):
    # A string: OpenEXR int attributes are 32-bit signed and a CRC-32 needs the full unsigned range.
    return f"{zlib.crc32(v.tobytes(), zlib.crc32(u.tobytes())):08x}"


def _read_parts(path, producer):
    """Return ``[(flow (H, W, 2) float32, user attributes), ...]``, one per part, or raise InputError."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            magic = handle.read(4)
    except OSError as error:
        raise _bad_file(path, f"cannot be opened ({error.strerror or error})", producer) from error
    if magic != _EXR_MAGIC:
        raise _bad_file(path, "is not an OpenEXR file (wrong magic number)", producer)
    try:
        with OpenEXR.File(str(path), separate_channels=True) as exr:
            parts = [_part_contents(path, part, producer) for part in exr.parts]
    except InputError:
        raise
    except Exception as error:  # the OpenEXR module raises RuntimeError, IndexError, ValueError, ...
        raise _bad_file(path, f"is truncated or corrupt ({type(error).__name__}: {error})", producer) from error
    if not parts:
        raise _bad_file(path, "holds no image parts", producer)
    return parts


def _part_contents(path, part, producer):
    channels = part.channels
    if "u" not in channels or "v" not in channels:
        raise _bad_file(path, f"has channels {sorted(channels)}, a flow file has u and v", producer)
    u, v = (np.array(channels[key].pixels, dtype=np.float32, copy=True) for key in ("u", "v"))
    if u.ndim != 2 or u.shape != v.shape:
        raise _bad_file(path, f"has u and v channels of shapes {u.shape} and {v.shape}", producer)
    header = part.header
    stored = header.get(_CHECKSUM)
    if stored is not None and stored != _checksum(u, v):
        raise _bad_file(path, "is corrupt (pixel checksum mismatch)", producer)
    attributes = {key: value for key, value in header.items()
                  if key not in _STANDARD_KEYS and key != _CHECKSUM}
    return np.stack([u, v], axis=-1), attributes


def _bad_file(path, problem, producer):
    return InputError(path, problem, producer or "delete the file and rebuild it", stale=path)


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
                attributes = exr.read_attributes(path, producer=FLOW_FIX)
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
            frames, flows = exr.read_flow_chunk(self.paths[number], producer=FLOW_FIX)
            self._cached = (number, flows)
        return self._cached[1]
