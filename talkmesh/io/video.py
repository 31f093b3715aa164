"""Video files and image sequences: streaming reader, reproducible H.264/FFV1 writer, muxing and probing.

Reading goes through OpenCV (MP4/H.264, MKV, MPEG-1 as in GRID); writing, muxing and probing go through
the ffmpeg binary bundled by ``imageio-ffmpeg`` (there is no ffprobe, so ``probe`` reads ffmpeg's own
packet listing). Frames are BGR uint8 everywhere, as in OpenCV.

Written files are reproducible: identical frames give identical bytes (one encoder thread, no metadata,
bit-exact flags), so cached workflow outputs do not change when nothing changed.
"""
import contextlib
import glob
import logging
import os
import re
import subprocess
from fractions import Fraction
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

log = logging.getLogger("talkmesh")

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
MAX_FRAME_SIZE = (7680, 4320)  # 8K UHD: larger frames are refused before a frame is decoded
MAX_FRAME_PIXELS = MAX_FRAME_SIZE[0] * MAX_FRAME_SIZE[1]
_NTSC_RATES = (Fraction(24000, 1001), Fraction(30000, 1001), Fraction(60000, 1001))
_BITEXACT = ["-map_metadata", "-1", "-fflags", "+bitexact", "-flags:v", "+bitexact", "-flags:a", "+bitexact"]
_STREAM_LINE = re.compile(r"Stream #\d+:\d+.*?: (Video|Audio): (\w+)(.*)")


def as_frame_rate(fps):
    """The exact frame rate meant by ``fps``: 29.97 means 30000/1001 (likewise 23.976 and 59.94).

    Parameters
    ----------
    fps : float, int, str or Fraction

    Returns
    -------
    Fraction
    """
    rate = Fraction(fps) if not isinstance(fps, float) else Fraction(fps).limit_denominator(1001)
    for ntsc in _NTSC_RATES:
        if abs(float(rate) - float(ntsc)) < 0.006:
            return ntsc
    if rate <= 0:
        raise ValueError(f"frame rate must be positive, got {fps!r}")
    return rate


def run_ffmpeg(arguments):
    """Run the bundled ffmpeg with ``arguments`` (a list of str); return the CompletedProcess (text)."""
    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", *map(str, arguments)]
    return subprocess.run(command, capture_output=True, text=True)


def ffmpeg_message(stderr):
    """The last line ffmpeg wrote to stderr, to quote in an error message."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    return lines[-1] if lines else "no message"


def probe(path):
    """Stream information of a video or audio file, from ffmpeg's header and packet listing.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
        ``duration_s``: the container's duration (float, or None if it states none);
        ``video``: None or a dict with ``codec``, ``width``, ``height``, ``fps`` (Fraction), ``frames``
        (packet count) and ``duration_s`` (first frame start to last frame end);
        ``audio``: None or a dict with ``codec``, ``sample_rate``, ``channels`` and ``duration_s``.
        Only the first video and the first audio stream are described.

    Raises
    ------
    InputError
        If the file is missing or ffmpeg cannot read it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "does not exist", "check the path")
    result = run_ffmpeg(["-i", path, "-map", "0:v:0?", "-map", "0:a:0?", "-c", "copy", "-f", "framecrc", "-"])
    if result.returncode != 0:
        raise InputError(path, f"is not a readable video or audio file (ffmpeg: {ffmpeg_message(result.stderr)})",
                         "check that it plays; re-export it as MP4 (H.264/AAC) or WAV")
    info = {"duration_s": None, "video": None, "audio": None}
    duration = re.search(r"Duration: (\d+):(\d+):(\d+\.\d+)", result.stderr)
    if duration:
        hours, minutes, seconds = duration.groups()
        info["duration_s"] = int(hours) * 3600 + int(minutes) * 60 + float(seconds)
    for kind, codec, rest in _STREAM_LINE.findall(result.stderr.split("Stream mapping:")[0]):
        key = kind.lower()
        if info[key] is not None:
            continue
        if key == "video":
            size = re.search(r", (\d+)x(\d+)", rest)
            rate = re.search(r", ([\d.]+(?:/\d+)?) fps", rest)
            info[key] = {"codec": codec, "width": int(size.group(1)), "height": int(size.group(2)),
                         "fps": as_frame_rate(float(rate.group(1))) if rate else None}
        else:
            sample_rate = re.search(r", (\d+) Hz", rest)
            channels = re.search(r"Hz, (mono|stereo|\d+ channels)", rest)
            channel_count = {"mono": 1, "stereo": 2}.get(channels.group(1)) if channels else None
            if channels and channel_count is None:
                channel_count = int(channels.group(1).split()[0])
            info[key] = {"codec": codec, "sample_rate": int(sample_rate.group(1)) if sample_rate else None,
                         "channels": channel_count}
    _add_packet_durations(result.stdout, info)
    return info


def _add_packet_durations(listing, info):
    """Fill ``duration_s`` (and ``frames`` for video) of each stream from a framecrc packet listing."""
    time_bases, kinds, spans, counts = {}, {}, {}, {}
    for line in listing.splitlines():
        if line.startswith("#tb "):
            stream, base = line[4:].split(":")
            time_bases[int(stream)] = Fraction(base.strip())
        elif line.startswith("#media_type "):
            stream, kind = line[12:].split(":")
            kinds[int(stream)] = kind.strip()
        elif line and not line.startswith("#"):
            stream, _, pts, duration = (int(field) for field in line.split(",")[:4])
            counts[stream] = counts.get(stream, 0) + 1
            # negative times are encoder priming (AAC's first 1024 samples) that players skip
            start, end = max(pts, 0), pts + duration
            if end > 0:
                first, last = spans.get(stream, (start, end))
                spans[stream] = (min(first, start), max(last, end))
    for stream, kind in kinds.items():
        if info.get(kind) is not None:
            first, last = spans.get(stream, (0, 0))
            info[kind]["duration_s"] = float((last - first) * time_bases[stream])
            if kind == "video":
                info[kind]["frames"] = counts.get(stream, 0)


def _check_complete(path, info):
    """A container whose header promises more time than its packets hold was cut short (MKV, MOV)."""
    streams_s = max(info[kind]["duration_s"] for kind in ("video", "audio") if info[kind] is not None)
    tolerance_s = 2 / float(info["video"]["fps"] or 25)
    if info["duration_s"] is not None and info["duration_s"] > streams_s + tolerance_s:
        raise InputError(path, f"is truncated: its header says {info['duration_s']:.2f} s, its streams hold "
                               f"{streams_s:.2f} s", "copy or export the video again")


def _image_files(path):
    """The files of an image sequence given as a folder or a printf pattern, or None for a video file."""
    path = str(path)
    if os.path.isdir(path):
        files = sorted(f for f in glob.glob(os.path.join(path, "*")) if f.lower().endswith(IMAGE_SUFFIXES))
        if not files:
            raise InputError(path, "is a folder without images", f"put frames ({', '.join(IMAGE_SUFFIXES)}) in it")
        return files
    if "%" in os.path.basename(path):
        files, index = [], 0 if os.path.exists(path % 0) else 1
        while os.path.exists(path % index):
            files.append(path % index)
            index += 1
        if not files:
            raise InputError(path, "matches no image (numbering must start at 0 or 1)",
                             "check the pattern, e.g. frames/%06d.png")
        return files
    return None


def video_frames(path):
    """The frames of a video, decoded one at a time: a generator of (H, W, 3) uint8 BGR (:class:`VideoReader`)."""
    for _, _, frame in VideoReader(path):
        yield frame


class VideoReader:
    """Stream the frames of a video file or an image sequence, one at a time.

    Parameters
    ----------
    path : str or Path
        A video file (MP4, MKV, MPEG-1 ...), a folder of images (sorted by name), or a printf pattern
        such as ``frames/%06d.png``.
    fps : float or Fraction, optional
        Required for image sequences; ignored for video files, whose own rate is used.

    Attributes
    ----------
    fps : float
    frame_rate : Fraction
        The exact rate (30000/1001 for NTSC 29.97).
    frame_count : int
    size : (int, int)
        (width, height) in pixels.
    timestamps : (frame_count,) float64
        Frame times in seconds, the first frame at 0.

    Iterating yields ``(index, time_s, frame)`` with ``frame`` an (height, width, 3) uint8 BGR array.

    Raises
    ------
    InputError
        If the file cannot be read, has no frames, or is cut short.
    """

    def __init__(self, path, fps=None):
        self.path = Path(path)
        self._images = _image_files(path)
        if self._images is not None:
            if fps is None:
                raise InputError(path, "is an image sequence without a frame rate",
                                 "give fps (for example 29.97) with the frames")
            self.frame_rate = as_frame_rate(fps)
            self.frame_count = len(self._images)
            first = self._read_image(self._images[0])
            self.size = (first.shape[1], first.shape[0])
        else:
            info = probe(path)
            if info["video"] is None or not info["video"]["frames"]:
                raise InputError(path, "has no video frames (empty, truncated, or audio only)",
                                 "give a complete video file with a picture stream")
            width, height = info["video"]["width"], info["video"]["height"]
            if width * height > MAX_FRAME_PIXELS:
                raise InputError(path, f"has {width}x{height} frames, more than the {MAX_FRAME_SIZE[0]}x"
                                       f"{MAX_FRAME_SIZE[1]} (8K) talkmesh reads",
                                 "scale it down first, e.g. ffmpeg -i in.mp4 -vf scale=1920:-2 out.mp4")
            _check_complete(path, info)
            capture = cv2.VideoCapture(str(path))
            ok, first = capture.read() if capture.isOpened() else (False, None)
            opencv_fps = capture.get(cv2.CAP_PROP_FPS)
            capture.release()
            if not ok:
                raise InputError(path, "cannot be decoded by OpenCV", "re-encode it as MP4 (H.264)")
            self.frame_rate = info["video"]["fps"] or as_frame_rate(opencv_fps)
            self.frame_count = info["video"]["frames"]
            self.size = (first.shape[1], first.shape[0])
        self.fps = float(self.frame_rate)
        self.timestamps = np.arange(self.frame_count) / self.fps

    def __len__(self):
        return self.frame_count

    def _read_image(self, file):
        frame = cv2.imread(file, cv2.IMREAD_COLOR)
        if frame is None:
            raise InputError(file, "is not a readable image", "re-export the frame as PNG")
        return frame

    def _frames(self):
        if self._images is not None:
            for file in self._images:
                frame = self._read_image(file)
                if (frame.shape[1], frame.shape[0]) != self.size:
                    raise InputError(file, f"is {frame.shape[1]}x{frame.shape[0]}, the first frame is "
                                           f"{self.size[0]}x{self.size[1]}", "give frames of one size")
                yield frame
            return
        capture = cv2.VideoCapture(str(self.path))
        try:
            for _ in range(self.frame_count):
                ok, frame = capture.read()
                if not ok:
                    break
                yield frame
        finally:
            capture.release()

    def __iter__(self):
        index = -1
        for index, frame in enumerate(self._frames()):
            yield index, float(self.timestamps[index]), frame
        if index + 1 < self.frame_count:
            raise InputError(self.path, f"ends after {index + 1} of its {self.frame_count} frames "
                                        "(truncated or corrupt)", "re-copy or re-encode the video")


def read_frames(path, indices=None, fps=None):
    """Decode the frames of a small clip into one array.

    Parameters
    ----------
    path : str or Path
        As for VideoReader.
    indices : sequence of int, optional
        Which frames; all if None.
    fps : float, optional
        For image sequences.

    Returns
    -------
    (k, height, width, 3) uint8
        BGR frames in the order of ``indices``.
    """
    reader = VideoReader(path, fps=fps)
    wanted = range(reader.frame_count) if indices is None else [int(i) for i in indices]
    outside = [i for i in wanted if not 0 <= i < reader.frame_count]
    if outside:
        raise IndexError(f"{path}: frames {outside[:5]} outside 0..{reader.frame_count - 1}")
    keep = set(wanted)
    frames = {}
    for index, _, frame in reader:
        if index in keep:
            frames[index] = frame
        if len(frames) == len(keep):
            break
    return np.stack([frames[i] for i in wanted]) if wanted else np.zeros((0, reader.size[1], reader.size[0], 3),
                                                                          np.uint8)


class VideoWriter:
    """Write frames to H.264 (MP4/MKV) or, losslessly, to FFV1 (MKV), atomically and reproducibly.

    Parameters
    ----------
    path : str or Path
        Output file; it appears only when the writer closes without error.
    fps : float or Fraction
        Frame rate; 29.97 is written as exactly 30000/1001.
    size : (int, int)
        (width, height) in pixels; both even for H.264 (yuv420p).
    crf : int
        libx264 quality, 0 (best) .. 51; 18 is visually lossless. crf 0 is lossless in luma only,
        since chroma is subsampled (yuv420p).
    lossless : bool
        FFV1 with full-resolution BGR (exact round trip), for intermediate videos; needs a ``.mkv`` path.
    channel_order : {"bgr", "rgb"}
        Channel order of the frames given to ``write`` (OpenCV's is BGR).

    Examples
    --------
    >>> with VideoWriter("out.mp4", fps=29.97, size=(320, 240)) as writer:
    ...     for frame in frames:          # (240, 320, 3) uint8 BGR
    ...         writer.write(frame)
    """

    def __init__(self, path, fps, size, crf=18, lossless=False, channel_order="bgr"):
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        self.frame_rate = as_frame_rate(fps)
        if channel_order not in ("bgr", "rgb"):
            raise ValueError(f"channel_order must be 'bgr' or 'rgb', got {channel_order!r}")
        if lossless:
            if self.path.suffix.lower() != ".mkv":
                raise ValueError(f"{path}: lossless (FFV1) video needs a .mkv path")
            codec, pixel_format, quality = "ffv1", "bgr0", ["-level", "3", "-slices", "4", "-slicecrc", "1"]
        else:
            if self.size[0] % 2 or self.size[1] % 2:
                raise ValueError(f"{path}: H.264 (yuv420p) needs an even width and height, got {self.size}")
            codec, pixel_format, quality = "libx264", "yuv420p", ["-crf", str(int(crf)), "-preset", "medium"]
        self._stack = contextlib.ExitStack()
        temporary = self._stack.enter_context(atomic_path(self.path))
        self._process = imageio_ffmpeg.write_frames(
            str(temporary), self.size, fps=self.frame_rate, codec=codec, pix_fmt_in=f"{channel_order}24",
            pix_fmt_out=pixel_format, quality=None, macro_block_size=1, ffmpeg_log_level="error",
            # swscale: exact rounding (its fast default darkens by 1-3 levels) and the same result on every CPU
            output_params=[*quality, "-threads", "1", "-sws_flags", "accurate_rnd+full_chroma_int+bitexact",
                           *_BITEXACT])
        self._process.send(None)
        self.frames_written = 0

    def write(self, frame):
        """Append one frame, a (height, width, 3) uint8 array in the writer's channel order."""
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.shape != (self.size[1], self.size[0], 3):
            raise ValueError(f"{self.path}: frame must be ({self.size[1]}, {self.size[0]}, 3) uint8, "
                             f"got {frame.shape} {frame.dtype}")
        self._process.send(np.ascontiguousarray(frame))
        self.frames_written += 1

    def close(self):
        """Finish encoding and move the file to its final name."""
        if self._process is None:
            return
        process, self._process = self._process, None
        try:
            process.close()
        except BaseException as error:
            self._discard(error)
            raise
        self._stack.close()

    def abort(self):
        """Stop encoding and remove the temporary file; nothing appears under ``path``."""
        if self._process is None:
            return
        process, self._process = self._process, None
        with contextlib.suppress(Exception):  # ffmpeg may already have failed; the file goes either way
            process.close()
        self._discard(RuntimeError("video writing aborted"))

    def _discard(self, error):
        # atomic_path removes its temporary file when an exception passes through it
        self._stack.__exit__(type(error), error, error.__traceback__)

    def __enter__(self):
        return self

    def __exit__(self, kind, error, traceback):
        if kind is None:
            self.close()
        else:
            self.abort()


def mux_audio(video_path, audio_path, out_path):
    """Combine a video's picture (copied, not re-encoded) with an audio file (as AAC) into an MP4.

    The result keeps the video's duration: the audio is padded with silence or cut to it.

    Parameters
    ----------
    video_path, audio_path, out_path : str or Path
        ``out_path`` should end in ``.mp4``; it is written atomically.
    """
    info = probe(video_path)
    if info["video"] is None:
        raise InputError(video_path, "has no video stream", "give the video to put the audio on")
    if probe(audio_path)["audio"] is None:
        raise InputError(audio_path, "has no audio stream", "give a WAV or other audio file")
    duration_s = f"{info['video']['duration_s']:.6f}"
    with atomic_path(out_path) as temporary:
        result = run_ffmpeg(["-y", "-i", video_path, "-i", audio_path, "-map", "0:v:0", "-map", "1:a:0",
                             "-c:v", "copy", "-c:a", "aac", "-b:a", "128k", "-af", f"apad=whole_dur={duration_s}",
                             "-t", duration_s, "-threads", "1", *_BITEXACT, temporary])
        if result.returncode != 0:
            raise RuntimeError(f"ffmpeg could not mux {video_path} and {audio_path}: "
                               f"{ffmpeg_message(result.stderr)}")


def concatenate(video_paths, out_path):
    """Join videos encoded with the same settings (e.g. chunks of one render) without re-encoding.

    Parameters
    ----------
    video_paths : sequence of str or Path
        In playing order.
    out_path : str or Path
        Written atomically; same container type as the suffix says.
    """
    with atomic_path(out_path) as temporary:
        listing = temporary.with_suffix(".txt")
        listing.write_text("".join(f"file '{Path(path).resolve()}'\n" for path in video_paths))
        try:
            result = run_ffmpeg(["-y", "-f", "concat", "-safe", "0", "-i", listing, "-c", "copy", *_BITEXACT,
                                 temporary])
        finally:
            listing.unlink()
        if result.returncode != 0:
            raise RuntimeError(f"ffmpeg could not join {len(video_paths)} videos into {out_path}: "
                               f"{ffmpeg_message(result.stderr)}")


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
