"""Video reading and writing: round trips, exact frame rates, muxing with A/V sync, determinism, bad input."""
from fractions import Fraction

import cv2
import numpy as np
import pytest
from conftest import real_data

from talkmesh.core.errors import InputError
from talkmesh.io import audio, video


def moving_frames(count, size=(160, 120), seed=0):
    """(count, height, width, 3) uint8 BGR: a smooth gradient with a moving bright square."""
    width, height = size
    y, x = np.mgrid[0:height, 0:width]
    frames = []
    for index in range(count):
        frame = np.stack([x * 255 // width, y * 255 // height, np.full_like(x, 90 + seed)], axis=-1)
        frame[30:60, 10 + 3 * index:40 + 3 * index] = (40, 220, 250)
        frames.append(frame.astype(np.uint8))
    return np.stack(frames)


def write(path, frames, fps, **options):
    with video.VideoWriter(path, fps, (frames.shape[2], frames.shape[1]), **options) as writer:
        for frame in frames:
            writer.write(frame)


def test_round_trip_at_29_97_keeps_count_rate_size_and_pixels(tmp_path):
    frames = moving_frames(30)
    path = tmp_path / "clip.mp4"
    write(path, frames, 29.97)
    reader = video.VideoReader(path)
    assert reader.frame_rate == Fraction(30000, 1001) and reader.fps == pytest.approx(29.97003)
    assert (reader.frame_count, reader.size) == (30, (160, 120))
    decoded = list(reader)
    assert [index for index, _, _ in decoded] == list(range(30))
    np.testing.assert_allclose([time for _, time, _ in decoded], np.arange(30) * 1001 / 30000)
    error = np.stack([frame for _, _, frame in decoded]).astype(float) - frames
    psnr_db = 10 * np.log10(255 ** 2 / np.mean(error ** 2))
    assert psnr_db > 34  # yuv420p (chroma at the square's edges) and OpenCV's YUV->BGR cost a few levels
    assert frames[0, 45, 20, 2] > 200 and decoded[0][2][45, 20, 2] > 200  # BGR stays BGR


def test_rgb_frames_are_accepted_when_declared(tmp_path):
    frames = moving_frames(5)
    write(tmp_path / "rgb.mp4", frames[..., ::-1].copy(), 25, channel_order="rgb")
    decoded = video.read_frames(tmp_path / "rgb.mp4")
    assert np.abs(decoded.astype(int) - frames).mean() < 3.0


def test_lossless_mkv_round_trips_exactly(tmp_path):
    frames = np.random.default_rng(1).integers(0, 256, (8, 33, 45, 3), dtype=np.uint8)  # odd size is fine
    path = tmp_path / "stabilized.mkv"
    write(path, frames, 25, lossless=True)
    np.testing.assert_array_equal(video.read_frames(path), frames)
    np.testing.assert_array_equal(video.read_frames(path, indices=[6, 2]), frames[[6, 2]])


def test_writer_is_deterministic(tmp_path):
    frames = moving_frames(20)
    write(tmp_path / "a.mp4", frames, 29.97)
    write(tmp_path / "b.mp4", frames, 29.97)
    assert (tmp_path / "a.mp4").read_bytes() == (tmp_path / "b.mp4").read_bytes()
    wav = tmp_path / "speech.wav"
    audio.write_wav(wav, 0.3 * np.sin(np.linspace(0, 900, 16000)), 16000)
    video.mux_audio(tmp_path / "a.mp4", wav, tmp_path / "a_av.mp4")
    video.mux_audio(tmp_path / "b.mp4", wav, tmp_path / "b_av.mp4")
    assert (tmp_path / "a_av.mp4").read_bytes() == (tmp_path / "b_av.mp4").read_bytes()


def test_failed_writing_leaves_no_file(tmp_path):
    path = tmp_path / "broken.mp4"
    with pytest.raises(ValueError, match="must be"):
        with video.VideoWriter(path, 25, (64, 48)) as writer:
            writer.write(np.zeros((48, 64, 3), np.uint8))
            writer.write(np.zeros((10, 10, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("audio_s", [0.6, 1.0, 1.7])
def test_mux_keeps_the_video_duration(tmp_path, audio_s):
    write(tmp_path / "picture.mp4", moving_frames(30), 29.97)
    wav = tmp_path / "speech.wav"
    audio.write_wav(wav, 0.3 * np.sin(np.linspace(0, 3000, int(audio_s * 16000))), 16000)
    out = tmp_path / "face.mp4"
    video.mux_audio(tmp_path / "picture.mp4", wav, out)
    info = video.probe(out)
    assert info["video"]["codec"] == "h264" and info["audio"]["codec"] == "aac"
    assert info["video"]["frames"] == 30
    assert info["audio"]["duration_s"] == pytest.approx(info["video"]["duration_s"], abs=1001 / 30000)
    assert video.VideoReader(out).frame_count == 30


def test_image_sequences_read_from_a_folder_or_a_pattern(tmp_path):
    frames = moving_frames(4)
    for index, frame in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"{index + 1:06d}.png"), frame)
    by_folder = video.VideoReader(tmp_path, fps=29.97)
    assert by_folder.frame_count == 4 and by_folder.frame_rate == Fraction(30000, 1001)
    np.testing.assert_array_equal(video.read_frames(str(tmp_path / "%06d.png"), fps=25), frames)
    with pytest.raises(InputError, match="without a frame rate"):
        video.VideoReader(tmp_path)


def test_unreadable_truncated_and_empty_videos_are_input_errors(tmp_path):
    (tmp_path / "text.mp4").write_text("not a video\n" * 50)
    with pytest.raises(InputError, match="text.mp4: is not a readable"):
        video.VideoReader(tmp_path / "text.mp4")
    noisy = np.random.default_rng(2).integers(0, 256, (30, 48, 64, 3), dtype=np.uint8)
    for suffix in (".mp4", ".mkv"):
        whole = tmp_path / f"whole{suffix}"
        write(whole, noisy, 25)
        data = whole.read_bytes()
        (tmp_path / f"cut{suffix}").write_bytes(data[:len(data) // 2])
        with pytest.raises(InputError, match=f"cut{suffix}: .*(truncated|not a readable)"):
            video.VideoReader(tmp_path / f"cut{suffix}")
    wav = tmp_path / "sound.wav"
    audio.write_wav(wav, 0.3 * np.sin(np.linspace(0, 900, 16000)), 16000)
    with pytest.raises(InputError, match="sound.wav: has no video frames"):
        video.VideoReader(wav)


def test_frame_rates_are_exact():
    assert video.as_frame_rate(29.97) == Fraction(30000, 1001)
    assert video.as_frame_rate(23.976) == Fraction(24000, 1001)
    assert video.as_frame_rate(25) == 25 and video.as_frame_rate("30000/1001") == Fraction(30000, 1001)


@pytest.mark.data
def test_every_grid_clip_reads_with_its_audio():
    files = sorted(real_data("video", "grid").glob("*.mpg"))
    assert files, "no GRID clips (.mpg) in the real data's video/grid/"
    for path in files:
        reader = video.VideoReader(path)
        assert (reader.frame_count, reader.fps, reader.size) == (75, 25.0, (360, 288)), path
        count = 0
        for index, time_s, frame in reader:
            assert frame.shape == (288, 360, 3) and frame.dtype == np.uint8
            count += 1
        assert count == 75
        info = video.probe(path)
        assert info["video"]["codec"] == "mpeg1video" and info["audio"]["sample_rate"] == 44100
        assert info["audio"]["duration_s"] == pytest.approx(3.0, abs=0.05)
