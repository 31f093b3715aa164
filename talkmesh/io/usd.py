"""Universal Scene Description (USD): an animated mesh with time-sampled points and its audio.

One stage holds one ``UsdGeom.Mesh`` whose points are sampled once per video frame (frame ``k`` at time
code ``k``, ``timeCodesPerSecond == framesPerSecond == fps``), so any USD tool (usdview, Blender, Houdini,
Maya, Omniverse) plays it at the speed of the speech, and a ``UsdMedia.SpatialAudio`` prim that points at the
utterance's audio, non-spatial, starting at time 0 with the first frame.

The mesh sequence is also read here (:func:`iterate_mesh_frames`), checked frame by frame, because every
exporter starts from the same folder of ``{frame:06d}.ply`` files.
"""
import logging
import os
import re
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress
from talkmesh.io.atomic import atomic_path
from talkmesh.io.ply import read_ply

log = logging.getLogger("talkmesh")

_FRAME_NAME = re.compile(r"\d+\.ply", re.IGNORECASE)
MESH_PATH = "/Face/Mesh"
AUDIO_PATH = "/Face/Audio"


def list_mesh_frames(folder):
    """The ``{frame:06d}.ply`` files of an animation folder, in frame order.

    Raises
    ------
    InputError
        When the folder does not exist or holds no numbered PLY file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "is not a folder of meshes", "give the folder of {frame:06d}.ply meshes")
    paths = sorted((path for path in folder.iterdir() if _FRAME_NAME.fullmatch(path.name)),
                   key=lambda path: int(path.stem))
    if not paths:
        raise InputError(folder, "holds no numbered PLY mesh (000000.ply, 000001.ply, ...)",
                         "run the MeshIK stage first, or point at the folder it wrote")
    return paths


def read_mesh_frame(path):
    """One PLY frame: vertices (n, 3) float64 and faces (m, 3) int64 (:func:`talkmesh.io.ply.read_ply`)."""
    return read_ply(path)


def count_frames(source):
    """How many frames a folder or a sized sequence holds (0 for a generator, whose length is unknown)."""
    if isinstance(source, (str, os.PathLike)):
        return len(list_mesh_frames(source))
    return len(source) if hasattr(source, "__len__") else 0


def iterate_mesh_frames(source, faces=None):
    """Yield the frames of an animation one at a time, each checked against the first.

    Parameters
    ----------
    source : str, Path or iterable of (n, 3) arrays
        A folder of ``{frame:06d}.ply`` meshes, or the vertex arrays themselves (a ``(T, n, 3)`` array works).
    faces : (m, 3) int, optional
        The connectivity every frame must have; PLY frames are compared with it, arrays are checked against its
        largest vertex id. ``None`` takes the first PLY frame's faces (arrays are then not checked against any).

    Yields
    ------
    where : str
        The frame's file, or ``"frame k"`` for arrays, for messages.
    vertices : (n, 3) float64

    Raises
    ------
    InputError
        When a frame has a different vertex count or different faces than the first, holds NaN or infinity,
        or the folder is empty.
    """
    if isinstance(source, (str, os.PathLike)):
        frames = ((str(path), *read_mesh_frame(path)) for path in list_mesh_frames(source))
    else:
        frames = ((f"frame {index}", vertices, None) for index, vertices in enumerate(source))
    faces = None if faces is None else np.asarray(faces, dtype=np.int64)
    vertex_count, first_where, count = None, None, 0
    for where, vertices, frame_faces in frames:
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise InputError(where, f"vertices have shape {vertices.shape}, not (n, 3)",
                             "give one (n, 3) array per frame")
        if vertex_count is None:
            vertex_count, first_where = len(vertices), where
            if faces is None:
                faces = frame_faces  # arrays without faces: only vertex counts and values are checked
            if faces is not None and faces.size and faces.max() >= vertex_count:
                raise InputError(where, f"has {vertex_count} vertices but the faces use vertex {int(faces.max())}",
                                 "give the meshes of the same rig as the faces")
        elif len(vertices) != vertex_count:
            raise InputError(where, f"has {len(vertices)} vertices, the first frame {first_where} has {vertex_count}",
                             "every frame of one animation must share one connectivity; rerun the MeshIK stage")
        if frame_faces is not None and faces is not None and not np.array_equal(frame_faces, faces):
            raise InputError(where, "has different triangles than the first frame or the rig",
                             "every frame of one animation must share one connectivity; rerun the MeshIK stage")
        if not np.isfinite(vertices).all():
            bad = int(np.flatnonzero(~np.isfinite(vertices).all(axis=1))[0])
            raise InputError(where, f"vertex {bad} is not finite ({vertices[bad].tolist()})",
                             "the MeshIK solve for this frame failed; rerun it")
        count += 1
        yield where, vertices
    if count == 0:
        raise InputError(source if isinstance(source, (str, os.PathLike)) else "the meshes", "holds no frame",
                         "give at least one mesh")


def write_usd(path, meshes, faces, fps, audio_path=None, up_axis="Y", meters_per_unit=0.01, name="Face"):
    """Write an animated mesh as a USD stage, one time sample of points per video frame.

    Parameters
    ----------
    path : str or Path
        ``.usda`` (text) or ``.usdc`` (binary crate); ``.usd`` is written as crate.
    meshes : str, Path or iterable of (n, 3) float
        A folder of ``{frame:06d}.ply`` meshes or the frames' vertices, in rig units (centimetres with the
        default ``meters_per_unit``), y up, z toward the viewer. Streamed: one frame is read at a time.
    faces : (m, 3) int
        Triangles shared by every frame.
    fps : float or Fraction
        Video frame rate (``Fraction(30000, 1001)`` for 29.97); frame ``k`` is time code ``k``.
    audio_path : str or Path, optional
        The utterance's audio, referenced (not copied) by a path relative to the stage's folder.
    up_axis : {"Y", "Z"}
        ``"Y"`` stores the rig's points as they are; ``"Z"`` rotates them +90 degrees about x first (so +y becomes
        +z and the face looks down -y, Blender's front view).
    meters_per_unit : float
        Stage metadata: the rig's unit in metres (0.01 for centimetres).
    name : str
        Name of the root prim (the stage's defaultPrim).

    Returns
    -------
    int
        Number of frames written.

    Raises
    ------
    InputError
        For a bad frame (see :func:`iterate_mesh_frames`) or a missing audio file.
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdMedia, Vt

    path = Path(path)
    if path.suffix.lower() not in (".usda", ".usdc", ".usd"):
        raise ValueError(f"{path}: a USD stage is written as .usda, .usdc or .usd")
    if up_axis not in ("Y", "Z"):
        raise ValueError(f"up_axis must be 'Y' or 'Z', got {up_axis!r}")
    fps = float(fps)
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (m, 3), got {faces.shape}")
    if audio_path is not None and not Path(audio_path).is_file():
        raise InputError(audio_path, "does not exist", "give the utterance's audio file, or no audio")

    stage = Usd.Stage.CreateInMemory()
    root = UsdGeom.Xform.Define(stage, f"/{name}")
    stage.SetDefaultPrim(root.GetPrim())
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up_axis == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetMetadata("comment", "written by talkmesh: speech-driven facial animation")

    mesh = UsdGeom.Mesh.Define(stage, f"/{name}/Mesh")
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # triangles as they are, not a Catmull-Clark cage
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))
    mesh.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(0.80, 0.64, 0.56)]))
    points_attribute = mesh.CreatePointsAttr()
    extent_attribute = mesh.CreateExtentAttr()

    progress = Progress("usd export", count_frames(meshes))
    frame_count = 0
    for frame, (_, vertices) in enumerate(iterate_mesh_frames(meshes, faces)):
        points = vertices.astype(np.float32)
        if up_axis == "Z":
            points = np.ascontiguousarray(points[:, [0, 2, 1]] * np.array([1, -1, 1], dtype=np.float32))
        points_attribute.Set(Vt.Vec3fArray.FromNumpy(points), Usd.TimeCode(frame))
        extent_attribute.Set(Vt.Vec3fArray.FromNumpy(np.stack([points.min(axis=0), points.max(axis=0)])),
                             Usd.TimeCode(frame))
        frame_count += 1
        progress.update()
    progress.close()
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(frame_count - 1)

    if audio_path is not None:
        audio = UsdMedia.SpatialAudio.Define(stage, f"/{name}/Audio")
        relative = os.path.relpath(Path(audio_path).resolve(), path.resolve().parent)
        audio.CreateFilePathAttr(Sdf.AssetPath(Path(relative).as_posix()))
        audio.CreateAuralModeAttr(UsdMedia.Tokens.nonSpatial)
        audio.CreatePlaybackModeAttr(UsdMedia.Tokens.onceFromStart)
        audio.CreateStartTimeAttr(Sdf.TimeCode(0))
        audio.CreateMediaOffsetAttr(0.0)

    with atomic_path(path) as temporary:
        arguments = {"format": "usdc"} if path.suffix.lower() == ".usd" else {}
        if not stage.GetRootLayer().Export(str(temporary), args=arguments):
            raise OSError(f"{path}: USD could not write the stage")
    return frame_count


def validate_usd(path):
    """Run every validator USD registers (``UsdValidation``, what ``usdchecker`` runs) on a stage.

    Returns
    -------
    list of (str, str, str)
        ``(severity, validator name, message)`` of every issue, severity one of ``"Error"``, ``"Warn"``,
        ``"Info"``; empty when the stage is clean.
    """
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise InputError(path, "USD cannot open it", "rewrite the stage")
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    issues = UsdValidation.ValidationContext(validators).Validate(stage)
    return [(str(issue.GetType()).rsplit(".", 1)[-1], issue.GetName(), issue.GetMessage()) for issue in issues]


def read_usd_points(path, frames=None):
    """The mesh points of a stage written by :func:`write_usd` at the given frames.

    Returns
    -------
    points : (len(frames), n, 3) float32
    fps : float
        The stage's timeCodesPerSecond.
    """
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetDefaultPrim().GetChild("Mesh"))
    attribute = mesh.GetPointsAttr()
    if frames is None:
        frames = [int(time) for time in attribute.GetTimeSamples()]
    points = np.stack([np.asarray(attribute.Get(Usd.TimeCode(frame)), dtype=np.float32) for frame in frames])
    return points, stage.GetTimeCodesPerSecond()
