"""A corpus of many takes: the clips and transcripts a configuration names, digitized into one stream of
frames that keeps every clip's boundaries, and each clip's speech aligned on its own.

``corpus.video`` names one video (the demo's case: everything stays as with a single recording), or many: a
folder of videos, a glob, or a list. ``corpus.transcript`` then gives the words of each clip: ``null`` for a
``<clip>.txt`` (or ``.TextGrid``, or GRID's ``.align`` word timing) beside each clip, a folder holding such
files, a glob or list of them (matched to the clips by name), or one ``.txt`` with one line per clip.

Bad takes, and what happens to them (a user would rather lose a take than the run only where no file of
theirs can fix it):

- audio shorter than its video by at most :data:`MAX_AUDIO_PAD_S` (GRID's are, by about 22 ms): padded with
  silence and accepted; shorter by more, or no audio: an error naming the clip;
- another frame size or frame rate than the first clip: an error naming the clip and the fix;
- no face found in its first frame: skipped with a warning (``info.json`` lists it under ``skipped``); an
  error when no clip has a face;
- a transcript that does not fit its audio (words that cannot be aligned, or known timing longer than the
  clip): an error naming the clip and its transcript; some clips with a transcript and others without: an
  error listing those without.

``info.json`` of a corpus of many takes lists the clips kept (``clips``: name, source, transcript,
``start_frame``, ``frame_count``); the stages that work along time (alignment, stabilization, the MMM's
sentence split and trajectories) never run across a boundary. ``frame_phones.tsv`` carries the clip of every
frame in a fourth column (`read_clip_starts`).
"""
import dataclasses
import glob
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.core.progress import Progress, log
from talkmesh.corpus import align as aligner
from talkmesh.io.audio import read_audio, write_wav
from talkmesh.io.records import write_json
from talkmesh.io.textgrid import Alignment, frame_labels, label_frames, read_align

# OpenCV, the video reader and digitize (numba through stabilize) are imported where a clip is read: the workflow
# imports this module at parse time for resolve_takes, and they would add 0.35 s to every Snakemake start

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mpg", ".mpeg", ".avi", ".mov", ".webm", ".m4v")
"""Files a folder or glob of clips is made of (other files beside them, such as transcripts, are not clips)."""

TRANSCRIPT_SUFFIXES = (".txt", ".TextGrid", ".align")
"""A clip's transcript beside it or in a transcript folder, looked for in this order."""

MAX_AUDIO_PAD_S = 0.2
"""Audio this much shorter than its video at most is padded with silence (GRID's is 22 ms short)."""

SAMPLE_RATE = aligner.SAMPLE_RATE


@dataclasses.dataclass(frozen=True)
class Take:
    """One clip of the corpus.

    Attributes
    ----------
    name : str
        The clip's file name without its suffix, unique in the corpus.
    video : str
    transcript : str or None
        A ``.txt``, ``.TextGrid`` or ``.align`` file, or None.
    text : str or None
        The words, when one transcript file gives a line per clip.
    """

    name: str
    video: str
    transcript: str = None
    text: str = None


def _has_glob(text):
    return any(character in text for character in "*?[")


def _video_files(video):
    """The clips a ``corpus.video`` value names, and whether it names a collection (folder, glob, list)."""
    if isinstance(video, (list, tuple)):
        if not video:
            raise InputError("config key corpus.video", "is an empty list", "list the corpus's video files")
        missing = [str(path) for path in video if not Path(path).is_file()]
        if missing:
            raise InputError(missing[0], f"does not exist ({len(missing)} of the {len(video)} corpus clips "
                                         "listed are missing)", "check the paths in corpus.video")
        return [str(path) for path in video], True
    video = str(video)
    if _has_glob(video):
        files = sorted(path for path in glob.glob(video) if Path(path).is_file())
        if not files:
            raise InputError("config key corpus.video", f"the pattern {video} matches no file",
                             "give a glob that matches the corpus's video files, a folder or a list")
        return files, True
    if Path(video).is_dir():
        files = sorted(str(path) for path in Path(video).iterdir()
                       if path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES)
        if files:
            return files, True
    return [video], False  # one video, or a folder of images (an image sequence)


def resolve_takes(video, transcript=None):
    """The corpus's clips, each with its transcript.

    Parameters
    ----------
    video : str or list of str
        ``corpus.video``: one video (or image sequence), a folder of videos, a glob, or a list.
    transcript : str or list of str, optional
        ``corpus.transcript`` (see the module's description). With one video it is that video's transcript, as
        given (its text file, TextGrid or ``.align`` file).

    Returns
    -------
    list of Take
        In the order of the list, or sorted by path for a folder or glob.

    Raises
    ------
    InputError
        No clip found, two clips of one name, a transcript file that is not a ``.txt`` with one line per clip, or
        a transcript for some clips but not others.
    """
    videos, many = _video_files(video)
    if not many:
        return [Take(Path(videos[0]).stem, videos[0], None if transcript is None else str(transcript))]
    names = {}
    for path in videos:
        name = Path(path).stem
        if name in names:
            raise InputError(path, f"has the same name as {names[name]}: clip names must be unique",
                             "rename one of the two clips")
        names[name] = path
    transcripts, texts = _transcript_files(transcript, names)
    takes = [Take(name, path, transcripts.get(name), texts.get(name)) for name, path in names.items()]
    without = [take.name for take in takes if take.transcript is None and take.text is None]
    if without and len(without) < len(takes):
        raise InputError("config key corpus.transcript", f"{len(without)} of the {len(takes)} corpus clips have "
                         f"no transcript: {', '.join(without[:8])}{' ...' if len(without) > 8 else ''}",
                         "put a <clip>.txt (or .TextGrid, or .align) beside each clip or in the corpus.transcript "
                         "folder, or leave those clips out of corpus.video")
    return takes


def _transcript_files(transcript, names):
    """``({name: file}, {name: text})`` for the clips, from a ``corpus.transcript`` value."""
    def beside(folders):
        found = {}
        for name, video in names.items():
            for folder in folders(video):
                candidates = [Path(folder) / f"{name}{suffix}" for suffix in TRANSCRIPT_SUFFIXES]
                match = next((str(path) for path in candidates if path.is_file()), None)
                if match:
                    found[name] = match
                    break
        return found

    if transcript is None:
        return beside(lambda video: [Path(video).parent]), {}
    if isinstance(transcript, (list, tuple)) or _has_glob(str(transcript)):
        files = transcript if isinstance(transcript, (list, tuple)) else sorted(glob.glob(str(transcript)))
        by_name = {Path(path).stem: str(path) for path in files}
        return {name: by_name[name] for name in names if name in by_name}, {}
    transcript = Path(transcript)
    if transcript.is_dir():
        return beside(lambda video: [transcript]), {}
    if transcript.suffix != ".txt":
        raise InputError(transcript, f"is one {transcript.suffix} file for {len(names)} corpus clips",
                         "give a folder (or glob) of one transcript per clip, or a .txt with one line per clip")
    try:
        lines = [line.strip() for line in transcript.read_text(encoding="utf-8-sig").splitlines() if line.strip()]
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(transcript, f"cannot be read as UTF-8 text ({error})",
                         "give a UTF-8 text file with one line per clip") from error
    if len(lines) != len(names):
        raise InputError(transcript, f"has {len(lines)} lines of text for {len(names)} corpus clips",
                         "give one line per clip, in the order of the clips (sorted by file name for a folder "
                         "or glob)")
    return {}, dict(zip(names, lines))


def take_settings(takes):
    """The takes as plain dicts, for a rule's ``params`` (a changed clip or transcript reruns the rule)."""
    return [dataclasses.asdict(take) for take in takes]


def transcript_files(takes):
    """The transcript files the takes name, for a rule's ``input``."""
    return [take.transcript for take in takes if take.transcript]


# ---------------------------------------------------------------------------------------------------------
# Digitize


def digitize_takes(takes, frames_path, info_path, audio_path, analysis_size):
    """Digitize the corpus: one clip as `talkmesh.corpus.digitize.digitize`, many into one stream.

    The clips' frames follow one another in ``frames_path`` and their audio in ``audio_path``, each clip's cut
    or padded to its video's length so that sound and picture stay together; ``info_path`` lists the clips
    kept and the clips skipped (see the module's description for which are which).

    Parameters
    ----------
    takes : list of Take or of dict
        From `resolve_takes` (dicts: `take_settings`).
    frames_path, info_path, audio_path : str or Path
        As for `talkmesh.corpus.digitize.digitize`.
    analysis_size : (int, int)
        (width, height).
    """
    import cv2

    from talkmesh.corpus.digitize import digitize
    from talkmesh.io.video import VideoWriter

    takes = [take if isinstance(take, Take) else Take(**take) for take in takes]
    if len(takes) == 1:
        digitize(takes[0].video, frames_path, info_path, audio_path, analysis_size)
        return
    readers, skipped = _check_takes(takes, analysis_size)
    first = readers[0][1]
    total = sum(reader.frame_count for _, reader in readers)
    progress = Progress(f"digitize {len(readers)} clips", total)
    clips, sounds, start = [], [], 0
    with VideoWriter(frames_path, first.frame_rate, analysis_size, lossless=True) as writer:
        for take, reader in readers:
            sounds.append(_clip_audio(take, reader))
            for _, _, frame in reader:
                writer.write(cv2.resize(frame, tuple(analysis_size), interpolation=cv2.INTER_AREA))
                progress.update()
            clips.append({"name": take.name, "source": take.video, "transcript": take.transcript,
                          "start_frame": start, "frame_count": reader.frame_count})
            start += reader.frame_count
    progress.close()
    write_wav(audio_path, np.concatenate(sounds), SAMPLE_RATE)
    info = {"source": readers[0][0].video, "source_size": list(first.size), "analysis_size": list(analysis_size),
            "fps": first.fps, "frame_rate": str(Fraction(first.frame_rate)), "frame_count": total,
            "timestamps_s": [round(index / first.fps, 6) for index in range(total)],
            "clips": clips, "skipped": skipped}
    write_json(info_path, info)


def _check_takes(takes, analysis_size):
    """Open every clip and check it against the first before anything is written.

    Returns ``[(take, reader)]`` of the clips kept and ``[{name, source, reason}]`` of those skipped.
    """
    import cv2

    from talkmesh.corpus.digitize import MIN_FRAMES
    from talkmesh.corpus.face_regions import detect_face
    from talkmesh.io.video import VideoReader

    readers, skipped = [], []
    for take in takes:
        reader = VideoReader(take.video)
        if reader.frame_count < MIN_FRAMES:
            raise InputError(take.video, f"has {reader.frame_count} frame(s)",
                             "give clips of at least a few frames, or leave it out of corpus.video")
        if readers:
            first_take, first = readers[0]
            if reader.size != first.size:
                raise InputError(take.video, f"is {reader.size[0]}x{reader.size[1]}, the corpus's first clip "
                                             f"({first_take.name}) is {first.size[0]}x{first.size[1]}",
                                 f"re-encode it at {first.size[0]}x{first.size[1]} (ffmpeg -i in -vf "
                                 f"scale={first.size[0]}:{first.size[1]} out), or leave it out of corpus.video")
            if reader.frame_rate != first.frame_rate:
                raise InputError(take.video, f"runs at {reader.fps:.3f} frames/s, the corpus's first clip "
                                             f"({first_take.name}) at {first.fps:.3f}",
                                 f"re-encode it at {first.fps:g} frames/s (ffmpeg -i in -r {first.fps:g} out), or "
                                 "leave it out of corpus.video")
        _, _, frame = next(iter(reader))
        if detect_face(cv2.resize(frame, tuple(analysis_size), interpolation=cv2.INTER_AREA)) is None:
            log.warning(f"{take.video}: no face found in its first frame; this clip is skipped (it is listed "
                        "under 'skipped' in info.json)")
            skipped.append({"name": take.name, "source": take.video, "reason": "no face in its first frame"})
            continue
        readers.append((take, reader))
    if not readers:
        raise InputError("config key corpus.video", f"no face was found in the first frame of any of its "
                         f"{len(takes)} clips", "give frontal videos of the speaker's face")
    return readers, skipped


def _clip_audio(take, reader):
    """The clip's sound at 16 kHz, cut or padded with silence to its video's length. (n,) float32"""
    samples, _ = read_audio(take.video, sample_rate=SAMPLE_RATE)
    wanted = round(reader.frame_count * SAMPLE_RATE / reader.fps)
    short = wanted - len(samples)
    if short > MAX_AUDIO_PAD_S * SAMPLE_RATE:
        raise InputError(take.video, f"its audio is {len(samples) / SAMPLE_RATE:.2f} s long, its video "
                                     f"{wanted / SAMPLE_RATE:.2f} s", "give the clip with its whole sound track, "
                                                                      "or leave it out of corpus.video")
    if short > 0:
        log.info(f"{take.video}: audio {1000 * short / SAMPLE_RATE:.0f} ms shorter than the video, padded with "
                 "silence")
        return np.concatenate([samples, np.zeros(short, np.float32)])
    return samples[:wanted]


# ---------------------------------------------------------------------------------------------------------
# Alignment, clip by clip


def align_takes(audio_path, takes, info_path, textgrid_path, labels_path):
    """Force-align the corpus: one video as a whole, many clip by clip (no alignment spans two takes).

    Writes the corpus's TextGrid (the clips' alignments one after the other) and its frame phones
    (`talkmesh.io.textgrid.label_frames`; with many clips, each frame's clip in a fourth column).

    Parameters
    ----------
    audio_path : str or Path
        The digitized corpus audio (16 kHz mono).
    takes : list of Take or of dict
    info_path : str or Path
        The digitized corpus's ``info.json``.
    textgrid_path, labels_path : str or Path

    Raises
    ------
    InputError
        A clip whose words cannot be aligned to its speech, or whose known timing does not fit it: the message
        names the clip and its transcript.
    """
    from talkmesh.corpus.digitize import read_info

    takes = {take.name: take for take in (take if isinstance(take, Take) else Take(**take) for take in takes)}
    info = read_info(info_path)
    fps = info["fps"]
    if "clips" not in info:
        take = next(iter(takes.values()))
        alignment = aligner.align(audio_path, **_transcript_arguments(take))
        label_frames(alignment, fps, info["frame_count"], textgrid_path, labels_path)
        return
    samples, _ = read_audio(audio_path, sample_rate=SAMPLE_RATE)
    words, phones, labels, names = [], [], [], []
    progress = Progress(f"align {len(info['clips'])} clips", info["frame_count"])
    with tempfile.TemporaryDirectory() as folder:
        for clip in info["clips"]:
            take = takes[clip["name"]]
            start_s, duration_s = clip["start_frame"] / fps, clip["frame_count"] / fps
            first = round(start_s * SAMPLE_RATE)
            piece = Path(folder) / f"{take.name}.wav"
            write_wav(piece, samples[first:first + round(duration_s * SAMPLE_RATE)], SAMPLE_RATE)
            alignment = _align_clip(take, piece, duration_s)
            words += [dataclasses.replace(word, start_s=word.start_s + start_s, end_s=word.end_s + start_s)
                      for word in alignment.words]
            phones += [dataclasses.replace(phone, start_s=phone.start_s + start_s, end_s=phone.end_s + start_s)
                       for phone in alignment.phones]
            labels += frame_labels(alignment, fps, clip["frame_count"])
            names += [take.name] * clip["frame_count"]
            progress.update(clip["frame_count"])
    progress.close()
    corpus = Alignment(words=words, phones=phones, duration_s=info["frame_count"] / fps)
    label_frames(corpus, fps, info["frame_count"], textgrid_path, labels_path, labels=labels, clips=names)


def has_known_timing(take):
    """Whether a take's transcript gives its word timing (a ``.align`` or ``.TextGrid`` file)."""
    return Path(take.transcript or "").suffix in (".align", ".TextGrid")


def within_span(alignment, start_s, end_s):
    """The part of an alignment from ``start_s`` to ``end_s``, in that part's own time."""
    def part(segments):
        return [dataclasses.replace(segment, start_s=segment.start_s - start_s, end_s=segment.end_s - start_s)
                for segment in segments if start_s <= 0.5 * (segment.start_s + segment.end_s) < end_s]

    return Alignment(words=part(alignment.words), phones=part(alignment.phones), duration_s=end_s - start_s)


def _transcript_arguments(take):
    """``align``'s ``transcript`` or ``textgrid`` for a take: a text file, the words of a known timing, a
    TextGrid, a line of text, or nothing (the words are recognized)."""
    if take.text is not None:
        return {"transcript": take.text}
    if take.transcript is None:
        return {}
    return transcript_arguments(take.transcript)


def transcript_arguments(path):
    """``align``'s ``transcript`` or ``textgrid`` for a transcript file: a TextGrid as it is, the words of a
    ``.align`` word timing (its timing is for measuring, never used), a text file as it is."""
    path = Path(path)
    if path.suffix == ".TextGrid":
        return {"textgrid": path}
    if path.suffix == ".align":
        return {"transcript": " ".join(word.label for word in read_align(path).words)}
    return {"transcript": path}


def _align_clip(take, audio_path, duration_s):
    """One clip's alignment, in its own time; errors name the clip rather than the temporary audio file."""
    where = f"corpus clip {take.name} ({take.video}, transcript {take.transcript or take.text or 'none'})"
    if take.transcript and Path(take.transcript).suffix == ".align":
        known = read_align(take.transcript)
        if known.words[-1].end_s > duration_s + 0.04:
            raise InputError(where, f"its word timing ends at {known.words[-1].end_s:.2f} s, after the clip's "
                                    f"{duration_s:.2f} s", "give the .align file made for this clip")
    try:
        return aligner.align(audio_path, **_transcript_arguments(take))
    except InputError as error:
        raise InputError(where, error.problem, error.fix) from error
