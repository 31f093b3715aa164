"""Tracking a synthesized face (the speech path): the pasted frames are face.mp4's pictures before H.264,
the frames are tracked enlarged to the corpus video's size with the points given back in the face's pixels,
and bad frames are input errors that write nothing."""
import json

import cv2
import numpy as np
import pytest
from scipy.io import wavfile

from talkmesh.core.errors import InputError
from talkmesh.io.video import VideoReader, VideoWriter
from talkmesh.mmm.paste import paste_face, pasted_frames
from talkmesh.studio.textures import noise_texture
from talkmesh.tracking.clips import track_synthesized

FACE = (160, 120)     # the analysis size of this small corpus (width, height)
SOURCE = (320, 240)   # its video's size
BOX = (50, 60, 110, 100)
FPS = 25.0


def info_file(folder):
    path = folder / "info.json"
    path.write_text(json.dumps({"source_size": list(SOURCE), "analysis_size": list(FACE), "fps": FPS}))
    return path


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """A still 'stabilized corpus' of 40 textured frames (20 silent), its mouth box, and a 12-frame mouth video."""
    folder = tmp_path_factory.mktemp("paste")
    texture = noise_texture(5, (200, 160))
    with VideoWriter(folder / "stabilized.mkv", FPS, FACE, lossless=True) as writer:
        for index in range(40):
            gray = np.roll(texture, index, axis=1)[:FACE[1], :FACE[0]]
            writer.write(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
    np.savez(folder / "head_motion.npz", mouth_box=np.array(BOX))
    with open(folder / "frame_phones.tsv", "w") as stream:
        stream.write("frame\ttime_s\tphone\n")
        for index in range(40):
            stream.write(f"{index}\t{index / FPS:.6f}\t{'SIL' if index < 20 else 'AA'}\n")
    crop = (BOX[2] - BOX[0], BOX[3] - BOX[1])
    with VideoWriter(folder / "mouth.mkv", FPS, crop, lossless=True) as writer:
        for index in range(12):
            mouth = np.full((crop[1], crop[0], 3), (60, 70, 170), np.uint8)
            cv2.ellipse(mouth, (crop[0] // 2, crop[1] // 2), (20, 2 + index), 0, 0, 360, (20, 10, 10), -1)
            writer.write(mouth)
    wavfile.write(folder / "audio.wav", 16000, np.zeros(8000, np.int16))
    return folder


def test_pasted_frames_are_the_face_videos_pictures_before_compression(corpus):
    inputs = [corpus / name for name in ("mouth.mkv", "stabilized.mkv", "head_motion.npz", "frame_phones.tsv")]
    frames = list(pasted_frames(*inputs))
    assert len(frames) == 12 and frames[0].shape == (FACE[1], FACE[0], 3) and frames[0].dtype == np.uint8
    paste_face(*inputs, corpus / "audio.wav", FPS, corpus / "face.mp4")
    encoded = [frame for _, _, frame in VideoReader(corpus / "face.mp4")]
    assert len(encoded) == 12
    difference = np.abs(np.stack(encoded).astype(float) - np.stack(frames))
    assert difference.mean() < 3.0  # H.264 at crf 18 (measured 1.6 on the demo's faces)
    # the mouth opens in the pasted box: its dark ellipse grows from frame to frame
    x0, y0, x1, y1 = BOX
    dark = [(frame[y0:y1, x0:x1, 2] < 60).sum() for frame in frames]
    assert dark[-1] > 3 * dark[0]


def moving_face(count=30):
    """Frames of a textured plane drifting by sub-pixel steps at the face size, and the true 48 points in each."""
    texture = noise_texture(9, (240, 200))
    rng = np.random.default_rng(4)
    start = np.column_stack([rng.uniform(40, 120, 48), rng.uniform(30, 90, 48)])
    frames, truth = [], []
    for index in range(count):
        shift = np.array([0.23 * index + 1.5 * np.sin(index / 5), 0.11 * index - np.cos(index / 7)])
        affine = np.array([[1.0, 0.0, shift[0] - 40], [0.0, 1.0, shift[1] - 40]])
        gray = cv2.warpAffine(texture, affine, FACE, flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
        frames.append(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
        truth.append(start + shift)
    return frames, np.stack(truth)


def clicks_file(folder, points_at_face_size):
    """The first frame's points as the user clicked them on the corpus video (SOURCE pixels)."""
    path = folder / "points.json"
    scale = np.array(SOURCE) / np.array(FACE)
    path.write_text(json.dumps({"points": ((points_at_face_size + 0.5) * scale - 0.5).tolist()}))
    return path


def test_tracks_enlarged_to_the_corpus_size_and_gives_points_in_the_faces_pixels(tmp_path):
    frames, truth = moving_face()
    points, info = clicks_file(tmp_path, truth[0]), info_file(tmp_path)
    track_synthesized(iter(frames), tmp_path / "track.npz", points, info, fps=FPS)
    track_synthesized(iter(frames), tmp_path / "track_small.npz", points, info, fps=FPS, track_size=FACE)
    with np.load(tmp_path / "track.npz") as result, np.load(tmp_path / "track_small.npz") as small:
        assert result["points"].shape == (30, 48, 2) and result["flags"].shape == (30, 48)
        assert np.array_equal(result["stabilized_points"], result["points"])
        assert result["image_size"].tolist() == list(FACE) and float(result["fps"]) == FPS
        error = np.linalg.norm(result["points"] - truth, axis=-1)
        small_error = np.linalg.norm(small["points"] - truth, axis=-1)
        assert np.abs(result["points"][0] - truth[0]).max() < 1e-9  # the clicks, mapped back exactly
        # measured 0.027 px mean enlarged (0.031 on the last 5 frames: no drift), 0.035 px at the face's own size
        assert error.mean() < 0.04 and error[-5:].mean() < 0.05 and error.mean() < small_error.mean() * 1.1
        assert result["fb_error_px"].max() < 0.5


def test_a_face_video_file_is_tracked_like_its_frames(tmp_path):
    frames, truth = moving_face(12)
    with VideoWriter(tmp_path / "face.mkv", FPS, FACE, lossless=True) as writer:
        for frame in frames:
            writer.write(frame)
    points, info = clicks_file(tmp_path, truth[0]), info_file(tmp_path)
    track_synthesized(tmp_path / "face.mkv", tmp_path / "from_file.npz", points, info)
    track_synthesized(frames, tmp_path / "from_frames.npz", points, info, fps=FPS)
    with np.load(tmp_path / "from_file.npz") as from_file, np.load(tmp_path / "from_frames.npz") as from_frames:
        assert np.allclose(from_file["points"], from_frames["points"], atol=1e-6)
        assert float(from_file["fps"]) == pytest.approx(FPS)


def test_frames_of_another_size_or_none_are_input_errors_that_write_nothing(tmp_path):
    frames, truth = moving_face(3)
    points, info = clicks_file(tmp_path, truth[0]), info_file(tmp_path)
    big = [cv2.resize(frame, SOURCE) for frame in frames]
    with pytest.raises(InputError, match=r"has 320x240, the corpus analysis size is 160x120.*synthesize the mouth again"):
        track_synthesized(big, tmp_path / "track.npz", points, info, fps=FPS)
    with pytest.raises(InputError, match="has no frames"):
        track_synthesized([], tmp_path / "track.npz", points, info, fps=FPS)
    with pytest.raises(ValueError, match="fps"):
        track_synthesized(frames, tmp_path / "track.npz", points, info)
    assert not (tmp_path / "track.npz").exists()
