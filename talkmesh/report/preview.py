"""The preview a person judges in seconds: the face video with its tracked points beside the mesh, with the audio.

``preview.mp4`` has three panels of one height: the face video (scaled) with the 48 tracked points drawn, the
animated mesh rendered shaded from the front, and from a three-quarter view (turned about the vertical axis).
The camera frames the first mesh once, so head-free motion of the mesh shows as it is. H.264 (yuv420p, even
sizes) with the audio as AAC, so it plays in a browser and on a phone.
"""
import logging
import tempfile
from pathlib import Path

import cv2
import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.geometry import vertex_normals
from talkmesh.core.progress import Progress
from talkmesh.core.render import Camera, rasterize, shade
from talkmesh.io.ply import read_ply
from talkmesh.io.usd import count_frames, iterate_mesh_frames, list_mesh_frames
from talkmesh.io.video import VideoReader, VideoWriter, mux_audio, probe

log = logging.getLogger("talkmesh")

CLAY_BGR = (0.62, 0.70, 0.80)  # a warm clay, so shading reads as shape and not as skin
BACKGROUND_BGR = (0.16, 0.15, 0.14)
POINT_BGR = (80, 255, 80)
FIELD_OF_VIEW_DEG = 20.0


def even(value):
    """The nearest even integer at least 2 (H.264 in yuv420p needs even sizes)."""
    return max(2, int(round(value / 2.0)) * 2)


def view_rotation(yaw_deg):
    """Rig frame (x to the subject's left, y up, z out of the face) to camera frame (x right, y down, z forward)
    for a camera in front of the face turned ``yaw_deg`` about the vertical axis (positive: toward the subject's
    left side).

    Returns
    -------
    (3, 3) float64
    """
    yaw = np.radians(yaw_deg)
    turn = np.array([[np.cos(yaw), 0.0, -np.sin(yaw)], [0.0, 1.0, 0.0], [np.sin(yaw), 0.0, np.cos(yaw)]])
    facing = np.diag([1.0, -1.0, -1.0])  # looking at the face: rig y up is image down-negative, rig z at the camera
    return facing @ turn


class MeshViews:
    """Shaded renders of one animated mesh from fixed cameras framed on its first frame.

    Parameters
    ----------
    first : (n, 3) float64
        The first frame's vertices, rig units.
    faces : (m, 3) int
    size : (int, int)
        Panel (width, height) in pixels.
    yaws_deg : sequence of float
        One view per yaw; 0 is the front.
    supersample : int
        Anti-aliasing sub-pixels per pixel along each axis.
    fill : float
        Fraction of the panel height the mesh's largest extent spans.
    """

    def __init__(self, first, faces, size, yaws_deg=(0.0, 35.0), supersample=2, fill=0.85):
        first = np.asarray(first, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int32)
        self.camera = Camera.default(size[0], size[1], fov_deg=FIELD_OF_VIEW_DEG * size[0] / size[1])
        self.centre = 0.5 * (first.min(axis=0) + first.max(axis=0))
        radius = 0.5 * (first.max(axis=0) - first.min(axis=0)).max()
        half_height = np.tan(np.radians(FIELD_OF_VIEW_DEG) / 2.0)
        self.distance = radius / (fill * half_height) + radius
        self.rotations = [view_rotation(yaw) for yaw in yaws_deg]
        self.supersample = int(supersample)
        self.uv = np.zeros((len(first), 2))
        self.material_ids = np.zeros(len(self.faces), dtype=np.int32)
        self.textures = (np.full((1, 1, 3), CLAY_BGR, dtype=np.float32),)

    def render(self, vertices):
        """One ``(height, width, 3) uint8`` BGR image per view of the mesh ``vertices (n, 3)``."""
        images = []
        for rotation in self.rotations:
            camera_vertices = (np.asarray(vertices, dtype=np.float64) - self.centre) @ rotation.T
            camera_vertices[:, 2] += self.distance
            normals = vertex_normals(camera_vertices, self.faces)
            # Normals that face away (inside of the lips, a mesh wound the other way) are lit from the camera side.
            normals *= np.where(normals[:, 2:3] > 0, -1.0, 1.0)
            gbuffer = rasterize(self.camera, camera_vertices, self.faces, supersample=self.supersample)
            images.append(shade(gbuffer, camera_vertices, self.faces, self.uv, normals, self.material_ids,
                                self.textures, specular=0.15, shininess=24.0, background=BACKGROUND_BGR))
        return images


def draw_points(frame, points, scale, radius=None):
    """The frame with tracked points drawn as filled dots, ``points (48, 2)`` in the frame's pixels before
    ``scale``."""
    radius = radius or max(1, int(round(frame.shape[0] / 160)))
    shift = 4  # sub-pixel positions for cv2.circle
    for x, y in np.asarray(points, dtype=np.float64) * scale:
        if np.isfinite(x) and np.isfinite(y):
            cv2.circle(frame, (int(round(x * 2 ** shift)), int(round(y * 2 ** shift))), radius << shift, POINT_BGR,
                       -1, cv2.LINE_AA, shift)
    return frame


def compose_frame(video_frame, points, meshes_images, height):
    """The three panels side by side: ``(height, width, 3) uint8``."""
    scale = height / video_frame.shape[0]
    width = even(video_frame.shape[1] * scale)
    panel = cv2.resize(video_frame, (width, height), interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    panel = draw_points(panel, points, (width / video_frame.shape[1], scale))
    return np.concatenate([panel, *meshes_images], axis=1)


def write_preview(video_path, track_path, meshes, out_path, audio_path=None, height=240, supersample=2,
                  three_quarter_deg=35.0):
    """Write ``preview.mp4``: the face video with the tracked points beside the mesh from the front and at three
    quarters, with the audio.

    Parameters
    ----------
    video_path : str or Path
        The face video the points were tracked in (``face.mp4`` or a drive video).
    track_path : str or Path
        ``track.npz`` with ``points (T, 48, 2)``, image pixels of ``video_path``.
    meshes : str or Path
        The animation: a folder of ``{frame:06d}.ply``.
    out_path : str or Path
        The ``.mp4`` (written atomically).
    audio_path : str or Path, optional
        The audio; None takes the video's own audio if it has any.
    height : int
        Panel height in pixels (made even); the mesh panels are square.
    supersample : int
        Anti-aliasing of the mesh renders.
    three_quarter_deg : float
        Yaw of the second mesh view.

    Returns
    -------
    dict
        ``frames``, ``width``, ``height``, ``fps``.

    Raises
    ------
    InputError
        When the video, track and meshes disagree on the number of frames.
    """
    height = even(height)
    video = VideoReader(video_path)
    with np.load(track_path) as track:
        points = np.asarray(track["points"], dtype=np.float64)
    frame_count = count_frames(meshes)
    if not (len(points) == video.frame_count == frame_count):
        raise InputError(track_path, f"has {len(points)} frames of points, the video {video_path} "
                                     f"{video.frame_count} frames and the animation {frame_count} meshes",
                         "rerun tracking and MeshIK on this video")
    if audio_path is None and probe(video_path)["audio"] is not None:
        audio_path = video_path
    first, faces = read_ply(list_mesh_frames(meshes)[0])
    views = MeshViews(first, faces, (height, height), yaws_deg=(0.0, three_quarter_deg), supersample=supersample)
    width = even(video.size[0] * height / video.size[1]) + 2 * height
    progress = Progress(f"preview {Path(out_path).parent.name}", frame_count)
    out_path = Path(out_path)
    with tempfile.TemporaryDirectory(dir=out_path.parent, prefix=".preview-") as scratch:
        picture = Path(scratch) / "picture.mp4" if audio_path is not None else out_path
        with VideoWriter(picture, video.frame_rate, (width, height), crf=20) as writer:
            for (_, _, video_frame), (_, vertices), frame_points in zip(video, iterate_mesh_frames(meshes), points):
                writer.write(compose_frame(video_frame, frame_points, views.render(vertices), height))
                progress.update()
        progress.close()
        if audio_path is not None:
            mux_audio(picture, audio_path, out_path)
    return {"frames": frame_count, "width": width, "height": height, "fps": video.fps}
