"""A corpus of many takes: clips and transcripts resolved, digitized into one stream with their boundaries, each
clip aligned on its own; and each bad take refused with its name (or, without a face, skipped with a warning).

The takes are the tiny run's held-out renders (a face, espeak-ng speech, 29.97 fps), cut and re-encoded."""
import json
import logging
import shutil

import numpy as np
import pytest

from conftest import real_data
from talkmesh.core.errors import InputError
from talkmesh.corpus import stabilize
from talkmesh.corpus.digitize import read_clip_starts, read_frame_labels, stabilize_corpus
from talkmesh.corpus.takes import align_takes, digitize_takes, resolve_takes
from talkmesh.io.audio import read_audio
from talkmesh.io.textgrid import read_align, read_textgrid
from talkmesh.io.video import VideoReader, run_ffmpeg
from talkmesh.mmm.phones import utterance_ranges

SIZE = (320, 240)


def ffmpeg(*arguments):
    result = run_ffmpeg(["-y", "-v", "error", *arguments])
    assert result.returncode == 0, result.stderr


@pytest.fixture
def clips(tiny_run, tmp_path):
    """A folder with two takes, ``a.mp4`` and ``b.mp4``, each with its ``.txt`` transcript beside it."""
    folder = tmp_path / "clips"
    folder.mkdir()
    for name, held_out in (("a", "heldout01"), ("b", "heldout02")):
        source = tiny_run / "demo" / "heldout" / held_out
        shutil.copy(source / "video.mp4", folder / f"{name}.mp4")
        shutil.copy(source / "transcript.txt", folder / f"{name}.txt")
    return folder


def digitized(takes, folder):
    paths = [folder / name for name in ("frames.mkv", "info.json", "audio.wav")]
    digitize_takes(takes, *paths, SIZE)
    return paths


def test_many_takes_keep_their_boundaries_and_each_is_aligned_on_its_own(clips, tmp_path):
    takes = resolve_takes(str(clips))
    assert [(take.name, take.transcript) for take in takes] == [("a", str(clips / "a.txt")), ("b", str(clips / "b.txt"))]
    frames, info_path, audio = digitized(takes, tmp_path)
    info = json.loads(info_path.read_text())
    counts = [VideoReader(clips / f"{name}.mp4").frame_count for name in "ab"]
    assert [(clip["name"], clip["start_frame"], clip["frame_count"]) for clip in info["clips"]] == [
        ("a", 0, counts[0]), ("b", counts[0], counts[1])]
    assert info["frame_count"] == VideoReader(frames).frame_count == sum(counts)
    samples, _ = read_audio(audio)
    assert len(samples) == round(sum(counts) / info["fps"] * 16000)  # each clip's sound the length of its picture
    align_takes(audio, takes, info_path, tmp_path / "alignment.TextGrid", tmp_path / "frame_phones.tsv")
    assert list(read_clip_starts(tmp_path / "frame_phones.tsv")) == [0, counts[0]]
    labels = read_frame_labels(tmp_path / "frame_phones.tsv")
    assert len(labels) == sum(counts)
    boundary_s = counts[0] / info["fps"]
    words = read_textgrid(tmp_path / "alignment.TextGrid").words
    first = [word.label for word in words if word.end_s <= boundary_s]
    second = [word.label for word in words if word.start_s >= boundary_s]
    assert " ".join(first + second) == " ".join(
        (clips / "a.txt").read_text().lower().replace(".", "").split() +
        (clips / "b.txt").read_text().lower().replace(".", "").split())
    assert len(first) >= 3 and len(second) >= 3  # no word straddles the boundary
    ranges = utterance_ranges(labels, clip_starts=[0, counts[0]])
    assert all(stop <= counts[0] or start >= counts[0] for start, stop in ranges)


def test_the_corpus_animation_is_tracked_take_by_take(clips, tiny_run, tmp_path):
    """The first take from its points, the second from them carried over onto its first frame; the truth of the
    held-out renders measures both."""
    from talkmesh.tracking.clips import track_corpus

    takes = resolve_takes(str(clips))
    frames, info_path, _ = digitized(takes, tmp_path)
    motion = tmp_path / "head_motion.npz"
    stabilize_corpus(frames, info_path, motion, tmp_path / "stabilized.mkv", tmp_path / "mouth.mkv")
    truths = [np.load(tiny_run / f"demo/truth/heldout/{name}.npz")["points"] for name in ("heldout01", "heldout02")]
    points = tmp_path / "points.json"
    points.write_text(json.dumps({"points": truths[0][0].tolist(), "image_size": [320, 240]}))  # the clicks
    track_corpus(info_path, tmp_path / "track.npz", points, motion)
    with np.load(tmp_path / "track.npz") as track:
        tracked, homographies, starts = track["points"], track["homographies"], list(track["clip_starts"])
    truth = np.concatenate(truths)
    assert tracked.shape == truth.shape and homographies.shape == (len(truth), 3, 3) and starts == [0, len(truths[0])]
    error = np.linalg.norm(tracked - truth, axis=-1).mean(axis=1)
    second = error[len(truths[0]):]
    print(f"take by take: point error {error[:len(truths[0])].mean():.2f} px (first take), {second.mean():.2f} px "
          f"(second, carried over: {second[0]:.2f} px on its first frame)")
    assert error.mean() < 1.0 and second[0] < 1.5


def test_audio_a_little_shorter_than_its_video_is_padded_with_silence(clips, tmp_path, caplog):
    duration_s = VideoReader(clips / "b.mp4").frame_count / VideoReader(clips / "b.mp4").fps
    ffmpeg("-i", clips / "b.mp4", "-c:v", "copy", "-af", f"atrim=0:{duration_s - 0.022:.3f}", "-c:a", "aac",
           tmp_path / "short.mp4")
    (clips / "b.mp4").unlink()
    shutil.move(tmp_path / "short.mp4", clips / "b.mp4")
    with caplog.at_level(logging.INFO, logger="talkmesh"):
        _, info_path, audio = digitized(resolve_takes(str(clips)), tmp_path)
    assert "shorter than the video, padded with silence" in caplog.text
    info = json.loads(info_path.read_text())
    assert len(read_audio(audio)[0]) == round(info["frame_count"] / info["fps"] * 16000)


def test_audio_much_shorter_than_its_video_is_refused_naming_the_clip(clips, tmp_path):
    ffmpeg("-i", clips / "b.mp4", "-c:v", "copy", "-af", "atrim=0:1.0", "-c:a", "aac", tmp_path / "short.mp4")
    shutil.move(tmp_path / "short.mp4", clips / "b.mp4")
    with pytest.raises(InputError, match=r"b\.mp4: its audio is 1\.0\d s long, its video 3\.\d+ s"):
        digitized(resolve_takes(str(clips)), tmp_path)
    assert not (tmp_path / "frames.mkv").exists() and not (tmp_path / "info.json").exists()


@pytest.mark.parametrize("kind, options, message", [
    ("size", ["-vf", "scale=160:120"], r"b\.mp4: is 160x120, the corpus's first clip \(a\) is 320x240; fix: re-encode"),
    ("rate", ["-r", "25"], r"b\.mp4: runs at 25\.000 frames/s, the corpus's first clip \(a\) at 29\.970; fix: "
                           r"re-encode it at 29\.97 frames/s"),
])
def test_a_take_of_another_frame_size_or_rate_is_refused_naming_it(clips, tmp_path, kind, options, message):
    ffmpeg("-i", clips / "b.mp4", *options, "-c:v", "libx264", "-c:a", "copy", tmp_path / "other.mp4")
    shutil.move(tmp_path / "other.mp4", clips / "b.mp4")
    with pytest.raises(InputError, match=message):
        digitized(resolve_takes(str(clips)), tmp_path)
    assert not (tmp_path / "frames.mkv").exists() and not (tmp_path / "info.json").exists()


def test_a_take_without_a_face_is_skipped_with_a_warning(clips, tmp_path, caplog):
    ffmpeg("-f", "lavfi", "-i", "color=c=gray:size=320x240:rate=30000/1001", "-f", "lavfi", "-i",
           "sine=frequency=220:sample_rate=16000", "-t", "2", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-c:a", "aac",
           clips / "c.mp4")
    (clips / "c.txt").write_text("a grey wall\n")
    with caplog.at_level(logging.WARNING, logger="talkmesh"):
        _, info_path, _ = digitized(resolve_takes(str(clips)), tmp_path)
    assert "c.mp4: no face found in its first frame; this clip is skipped" in caplog.text
    info = json.loads(info_path.read_text())
    assert [clip["name"] for clip in info["clips"]] == ["a", "b"]
    assert [(clip["name"], clip["reason"]) for clip in info["skipped"]] == [("c", "no face in its first frame")]
    shutil.copy(clips / "c.mp4", clips / "d.mp4")
    shutil.copy(clips / "c.txt", clips / "d.txt")
    with pytest.raises(InputError, match="no face was found in the first frame of any of its 2 clips"):
        digitized(resolve_takes([str(clips / "c.mp4"), str(clips / "d.mp4")]), tmp_path / "alone")


def test_a_transcript_that_does_not_fit_its_clip_names_the_clip(clips, tmp_path):
    (clips / "b.txt").write_text("zebras quantum seventeen absolutely nothing\n")
    takes = resolve_takes(str(clips))
    _, info_path, audio = digitized(takes, tmp_path)
    with pytest.raises(InputError, match=r"corpus clip b \(.*b\.mp4, transcript .*b\.txt\): the speech could not "
                                         r"be aligned"):
        align_takes(audio, takes, info_path, tmp_path / "alignment.TextGrid", tmp_path / "frame_phones.tsv")
    assert not (tmp_path / "alignment.TextGrid").exists() and not (tmp_path / "frame_phones.tsv").exists()
    (clips / "b.txt").unlink()
    (clips / "b.align").write_text("0 20000 sil\n20000 150000 peter\n150000 160000 sil\n")  # 6.4 s in a 3.5 s clip
    takes = resolve_takes(str(clips))
    with pytest.raises(InputError, match=r"corpus clip b .*: its word timing ends at 6\.00 s, after the clip's 3\.\d+ s"):
        align_takes(audio, takes, info_path, tmp_path / "alignment.TextGrid", tmp_path / "frame_phones.tsv")


def test_some_takes_with_a_transcript_and_others_without_are_refused(clips):
    shutil.copy(clips / "a.mp4", clips / "c.mp4")
    shutil.copy(clips / "a.mp4", clips / "d.mp4")
    with pytest.raises(InputError, match=r"corpus.transcript: 2 of the 4 corpus clips have no transcript: c, d; fix: "
                                         r"put a <clip>.txt"):
        resolve_takes(str(clips))
    with pytest.raises(InputError, match=r"has 1 lines of text for 4 corpus clips"):
        resolve_takes(str(clips / "*.mp4"), str(clips / "a.txt"))


def test_one_video_stays_one_take_with_its_transcript_as_given(tmp_path):
    video, transcript = tmp_path / "corpus.mp4", tmp_path / "corpus.txt"  # need not exist yet (the demo's)
    assert resolve_takes(str(video), str(transcript))[0].transcript == str(transcript)
    assert len(resolve_takes(str(video), str(transcript))) == 1


def test_a_grid_align_file_is_read_as_word_timing(tmp_path):
    path = tmp_path / "bbaf3s.align"
    path.write_text("0 17750 sil\n17750 22500 bin\n22500 27000 blue\n27000 28000 sp\n28000 31000 f\n"
                    "31000 74500 sil\n")
    alignment = read_align(path)
    assert [(word.start_s, word.end_s, word.label) for word in alignment.words] == [
        (0.71, 0.9, "bin"), (0.9, 1.08, "blue"), (1.12, 1.24, "f")]
    assert alignment.phones == [] and alignment.duration_s == 2.98
    path.write_text("0 17750 sil\n17750 bin\n")
    with pytest.raises(InputError, match=r"bbaf3s\.align: line 2 is '17750 bin', not 'start end word'"):
        read_align(path)
    path.write_text("0 17750 sil\n17000 22500 bin\n")
    with pytest.raises(InputError, match="line 2: 17000..22500 ends before it starts or overlaps"):
        read_align(path)


# --- GRID: real takes ------------------------------------------------------------------------------------


@pytest.mark.data
def test_grid_takes_are_digitized_and_stabilized_take_by_take(tmp_path):
    grid = real_data("video", "grid_s1")
    videos = [str(path) for path in sorted((grid / "video").glob("*.mpg"))[1:5]]
    takes = resolve_takes(videos, str(grid / "align"))
    assert all(take.transcript.endswith(".align") for take in takes)
    frames, info_path, audio = [tmp_path / name for name in ("frames.mkv", "info.json", "audio.wav")]
    digitize_takes(takes, frames, info_path, audio, (360, 288))
    info = json.loads(info_path.read_text())
    assert [clip["start_frame"] for clip in info["clips"]] == [0, 75, 150, 225]
    assert len(read_audio(audio)[0]) == 300 * 16000 // 25  # GRID's 22 ms short audio padded
    motion_path = tmp_path / "head_motion.npz"
    stabilize_corpus(frames, info_path, motion_path, tmp_path / "stabilized.mkv", tmp_path / "mouth.mkv")
    with np.load(motion_path) as motion:
        homographies, diverged, mask = motion["homographies"], motion["diverged"], motion["mask"]
        assert list(motion["clip_starts"]) == [0, 75, 150, 225]
    assert not diverged.any()
    rows, columns = np.nonzero(mask)
    scale, anisotropy = stabilize.homography_scale_shear(homographies, (columns.mean(), rows.mean()))
    assert 0.85 < scale.min() and scale.max() < 1.15 and anisotropy.max() < 1.1
    stills = [frame for _, _, frame in VideoReader(tmp_path / "stabilized.mkv")]
    raw = [frame for _, _, frame in VideoReader(frames)]
    stable_px = stabilize.frame_to_frame_jitter_px(stills, mask, [0, 75, 150, 225]).mean()
    raw_px = stabilize.frame_to_frame_jitter_px(raw, mask, [0, 75, 150, 225]).mean()
    print(f"GRID takes: rigid points move {raw_px:.3f} px a frame before stabilization, {stable_px:.3f} after")
    assert stable_px < 0.3 and stable_px < raw_px
