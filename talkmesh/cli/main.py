"""The ``talkmesh`` console script (``[project.scripts]`` in pyproject.toml): ``talkmesh animate ...``.

Only the standard library is imported until a command runs, so ``--help`` answers at once.
"""
import argparse
import sys
import time
from pathlib import Path

DESCRIPTION = """\
talkmesh animate: 3D facial animation of a line of speech, from a speaker's model.

Aligns the speech to its words and phones (pocketsphinx; without a transcript the words are recognized first,
less accurately), synthesizes the example-mesh weights of every frame at 29.97 fps with the model's phoneme
trajectory model, and writes the deliverables: a glTF 2.0 morph animation, ARKit curves in the Live Link Face
CSV layout, USD, the word/phone/viseme timeline, one PLY mesh per frame. The numbers are those the workflow's
rules give for the same utterance.

MODEL is a finished run's results/ folder, or the run's folder (snakemake --cores 2 makes one); the command reads
meshik/examples.npz, meshik/speech_model.npz, corpus/weights.npz and corpus/frame_phones.tsv from it.
AUDIO is any file ffmpeg reads (WAV, FLAC, MP3, M4A, a video with sound)."""

EPILOG = """\
output files (in the output folder):
  glb       animation.glb       the example meshes as morph targets, the weights keyed on every frame
  arkit     arkit.csv           one column per ARKit-named example (Live Link Face CSV layout)
  livelink  livelinkface.csv    Live Link Face's fixed 52 shapes and 9 rotations
  usd       animation.usdc      time-sampled points at 29.97 fps, the audio referenced
  timeline  timeline.tsv/.json  words, ARPAbet phones and the 15 Oculus visemes, in seconds
  ply       meshes/NNNNNN.ply   one mesh per frame
  (always)  alignment.TextGrid  the words and phones found

examples:
  talkmesh animate results line.wav --transcript "Good morning, Dave."
  talkmesh animate results line.flac --transcript line.txt --format glb,usd,timeline -o out/line
  talkmesh animate results --batch lines.tsv -o out      (one folder per line: out/<audio name>/)"""


def build_parser():
    """The argument parser of ``talkmesh`` and its ``animate`` command."""
    parser = argparse.ArgumentParser(prog="talkmesh", description="Speech-driven 3D facial animation.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    animate = commands.add_parser("animate", help="animate a line of speech from a finished run's model",
                                  description=DESCRIPTION, epilog=EPILOG,
                                  formatter_class=argparse.RawDescriptionHelpFormatter,
                                  usage="talkmesh animate [-h] [--transcript TEXT_OR_FILE] [--format FORMATS] "
                                        "[-o OUT] [--corpus-speaker] MODEL (AUDIO | --batch LINES.tsv)")
    animate.add_argument("model", metavar="MODEL", help="a finished run's results/ folder (or the run's folder)")
    animate.add_argument("audio", metavar="AUDIO", nargs="?", help="the speech to animate")
    animate.add_argument("-t", "--transcript", metavar="TEXT_OR_FILE",
                         help="the words spoken: the text, a UTF-8 text file, or a Praat TextGrid to use as the "
                              "alignment (default: none, the words are recognized)")
    animate.add_argument("-f", "--format", metavar="FORMATS", default="glb,arkit",
                         help="comma-separated, of glb, usd, arkit, livelink, timeline, ply (default: glb,arkit)")
    animate.add_argument("-o", "--out", metavar="OUT",
                         help="output folder (default: the audio file's name without its suffix, in the current "
                              "folder; with --batch: the current folder, one subfolder per line)")
    animate.add_argument("--batch", metavar="LINES.tsv",
                         help="animate every line of a tab-separated file of 'audio<TAB>transcript' (transcript "
                              "may be empty; paths relative to the file), loading the model once (default: none)")
    animate.add_argument("--corpus-speaker", action="store_true",
                         help="the corpus's speaker says the line: align it with his phone models (a run with "
                              "align.corpus_speaker: true makes them; default: off, pocketsphinx's alignment)")
    animate.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors (default: off)")
    return parser


def main(argv=None):
    """Run the command line; returns the exit status (0 done, 1 some batch line failed, 2 bad input)."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    if arguments.version:
        from talkmesh import __version__

        print(f"talkmesh {__version__}")
        return 0
    if arguments.command != "animate":
        parser.print_help()
        return 2
    if (arguments.audio is None) == (arguments.batch is None):
        print("talkmesh animate: error: give AUDIO or --batch LINES.tsv (one of the two)", file=sys.stderr)
        return 2
    if arguments.batch is not None and arguments.transcript is not None:
        print("talkmesh animate: error: --transcript goes with AUDIO; in --batch each line has its own",
              file=sys.stderr)
        return 2
    import logging

    from talkmesh.core.errors import InputError

    logger = logging.getLogger("talkmesh")
    level = logger.level
    if arguments.quiet:
        logger.setLevel(logging.ERROR)  # the library's warnings too (a phoneme the corpus never had)
    try:
        return _animate(arguments)
    except InputError as error:
        print(f"talkmesh animate: error: {error}", file=sys.stderr)
        return 2
    finally:
        logger.setLevel(level)


def _animate(arguments):
    from talkmesh.cli.animate import animate_utterance, batch_out_folders, load_model, parse_formats, read_batch
    from talkmesh.core.errors import InputError
    from talkmesh.corpus.align import load_decoders

    started = time.perf_counter()
    formats = parse_formats(arguments.format)
    if arguments.batch is not None:
        lines = read_batch(arguments.batch)
        folders = batch_out_folders(lines, Path(arguments.out or "."))
    else:
        lines = [(None, Path(arguments.audio), arguments.transcript)]
        folders = [Path(arguments.out) if arguments.out else Path(Path(arguments.audio).stem)]
    model = load_model(arguments.model)
    load_decoders(recognition=any(transcript is None for _, _, transcript in lines))
    failed = 0
    for (number, audio, transcript), folder in zip(lines, folders):
        try:
            result = animate_utterance(model, audio, folder, transcript=transcript, formats=formats,
                                       corpus_speaker=arguments.corpus_speaker)
        except InputError as error:
            if number is None:
                raise
            failed += 1
            print(f"talkmesh animate: error: {arguments.batch} line {number}: {error}", file=sys.stderr)
            continue
        if not arguments.quiet:
            print(f"{folder}: {', '.join(path.name for path in result['files'])} ({result['frame_count']} frames, "
                  f"{result['duration_s']:.2f} s of speech, {result['seconds']['total']:.2f} s)")
    if not arguments.quiet and len(lines) > 1:
        print(f"{len(lines) - failed} of {len(lines)} lines animated in {time.perf_counter() - started:.1f} s")
    return 1 if failed else 0


def console_script():
    """Entry point of the ``talkmesh`` console script."""
    sys.exit(main())


if __name__ == "__main__":
    console_script()
