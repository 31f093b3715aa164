"""The preview video: panels, points, mesh views, H.264 with audio, frame-count checks."""
import numpy as np
import pytest

from talkmesh.core.errors import InputError
from talkmesh.io.audio import write_wav
from talkmesh.io.ply import write_ply
from talkmesh.io.records import write_npz
from talkmesh.io.video import VideoReader, VideoWriter, probe, read_frames
from talkmesh.report.preview import BACKGROUND_BGR, MeshViews, view_rotation, write_preview


def test_view_rotation_looks_at_the_face_and_turns_to_three_quarters():
    front = view_rotation(0.0)
    np.testing.assert_allclose(front @ [0, 0, 1], [0, 0, -1])  # the face's normal points at the camera
    np.testing.assert_allclose(front @ [0, 1, 0], [0, -1, 0])  # rig up is image up
    np.testing.assert_allclose(front @ [1, 0, 0], [1, 0, 0])  # the subject's left is the image's right
    turned = view_rotation(35.0)
    assert np.isclose(np.linalg.det(turned), 1.0)
    np.testing.assert_allclose(-(turned @ [0, 0, 1])[2], np.cos(np.radians(35.0)))


def test_mesh_views_draw_the_mesh_lit_and_centred(rig):
    views = MeshViews(rig.neutral, rig.faces, (120, 120), supersample=1)
    front, turned = views.render(rig.neutral)
    background = np.round(np.array(BACKGROUND_BGR) * 255)
    for image in (front, turned):
        drawn = np.abs(image.astype(int) - background).max(axis=2) > 20
        rows, columns = np.nonzero(drawn)
        assert 0.1 < drawn.mean() < 0.7 and image[drawn].mean() > 90
        assert abs(columns.mean() - 59.5) < 12 and abs(rows.mean() - 59.5) < 12
    left, right = front[:, :60], front[:, 60:][:, ::-1]
    assert np.abs(left.astype(int) - right).mean() < np.abs(turned[:, :60].astype(int) - turned[:, 60:][:, ::-1]).mean()


def make_clip(folder, rig, frames=6, size=(64, 48)):
    video = folder / "face.mp4"
    with VideoWriter(video, 30000 / 1001, size) as writer:
        for frame in range(frames):
            writer.write(np.full((size[1], size[0], 3), 40 + 20 * frame, np.uint8))
    points = np.tile(np.linspace([8, 8], [56, 40], 48), (frames, 1, 1))
    write_npz(folder / "track.npz", {"points": points, "fps": np.float64(30000 / 1001)})
    meshes = folder / "meshes"
    jaw = rig.shapes["jawOpen"]
    for frame in range(frames):
        write_ply(meshes / f"{frame:06d}.ply", rig.neutral + jaw * frame / frames, rig.faces)
    audio = folder / "audio.wav"
    write_wav(audio, 0.1 * np.sin(np.arange(int(16000 * frames / 29.97)) * 0.05), 16000)
    return video, folder / "track.npz", meshes, audio


def test_preview_is_h264_with_audio_three_panels_and_every_frame(tmp_path, rig):
    video, track, meshes, audio = make_clip(tmp_path, rig)
    out = tmp_path / "preview.mp4"
    summary = write_preview(video, track, meshes, out, audio_path=audio, height=48, supersample=1)
    info = probe(out)
    assert summary == {"frames": 6, "width": 64 + 2 * 48, "height": 48, "fps": VideoReader(video).fps}
    assert info["video"]["codec"] == "h264" and info["audio"]["codec"] == "aac" and info["video"]["frames"] == 6
    first, last = read_frames(out, [0, 5])
    assert np.abs(first[:, 64:].astype(int) - last[:, 64:]).max() > 30  # the jaw opened
    assert not [path for path in tmp_path.iterdir() if path.name.startswith(".")]


def test_preview_refuses_a_track_of_another_length(tmp_path, rig):
    video, track, meshes, audio = make_clip(tmp_path, rig)
    write_npz(track, {"points": np.zeros((5, 48, 2)), "fps": np.float64(29.97)})
    with pytest.raises(InputError, match="track.npz: has 5 frames of points"):
        write_preview(video, track, meshes, tmp_path / "preview.mp4", audio_path=audio, height=48, supersample=1)
    assert not (tmp_path / "preview.mp4").exists()
