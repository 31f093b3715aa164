"""MMM on the demo corpus: build time, synthesis and analysis speed, reconstruction and held-out sentence quality.

Run after the workflow has produced ``results/corpus`` and ``results/speech`` in a run folder (default the
repository root):

    OPENBLAS_NUM_THREADS=1 python -m benchmarks.mmm [--run DIR] [--work DIR] [--stage ...]

(single-threaded BLAS: the analysis's small products run several times slower multi-threaded on a shared
machine). Writes ``results/benchmarks/mmm.json``. Stages:

- ``build``, ``analyze``: the model and the analysed corpus into ``--work`` (default
  ``/tmp/talkmesh-mmm-benchmark``), timed; ``analyze`` can be split over processes (``--chunk i --chunks n``);
- ``evaluate``: synthesis frames per second (the mouth crop of the 320x240 analysis frame, 1 and 2 numba
  threads), analysis frames per second, analysis→synthesis PSNR on the corpus test sentences, trajectory error,
  and the demo's held-out sentences measured as the ``metrics_speech_video`` rule measures them
  (`talkmesh.report.mouth_metrics`), for the trajectory model (the workflow's ``mmm.trajectory`` defaults) and the
  viseme-lookup baseline;
- ``workflow``: the whole model build as the workflow runs it on ``--cores 2`` (``mmm_build``, the chunked
  ``mmm_analyze``, ``mmm_train``), forced, in the run folder: ``workflow_model_build_s``.

The corpus is split into sentences at long silences (`talkmesh.mmm.phones.corpus_split`): the **test** set is
never seen by the model (no prototype, no path node, no phoneme statistics, no training), the **tune** set
trains the smoothness and variances, the rest build the model and the phoneme means.
"""
import argparse
import glob
import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.common import write_result  # noqa: E402
from talkmesh.core.settings import TrajectorySettings  # noqa: E402
from talkmesh.corpus.digitize import read_frame_labels  # noqa: E402
from talkmesh.io.video import VideoReader, read_frames  # noqa: E402
from talkmesh.mmm import analysis, morphable, phones, trajectory, warp  # noqa: E402
from talkmesh.mmm.synthesis import phoneme_models, training_options  # noqa: E402
from talkmesh.report import mouth_metrics
from talkmesh.tracking.point_sets import load_points  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def flow_paths():
    return sorted(glob.glob(str(RESULTS / "corpus" / "flow" / "*.exr")))


def stage_build(work):
    labels = read_frame_labels(RESULTS / "corpus" / "frame_phones.tsv")
    masks, _ = phones.corpus_split(labels)
    box = np.load(RESULTS / "corpus" / "head_motion.npz")["mouth_box"]
    started = time.perf_counter()
    model = morphable.build_model(RESULTS / "corpus" / "mouth.mkv", flow_paths(), train_frames=masks["train"],
                            mouth_box=box)
    build_s = time.perf_counter() - started
    model.save(work / "model.npz")
    (work / "build.json").write_text(json.dumps({"build_s": build_s, "info": model.info}, indent=1))
    return build_s


def stage_analyze(work, chunk=0, chunks=1, iterations=2, prior=1.0):
    model = morphable.load_model(work / "model.npz")
    count = VideoReader(RESULTS / "corpus" / "mouth.mkv").frame_count
    start, stop = count * chunk // chunks, count * (chunk + 1) // chunks
    started = time.perf_counter()
    result = analysis.analyze_frames(model, RESULTS / "corpus" / "mouth.mkv", flow_paths(), start, stop,
                                iterations=iterations, prior=prior)
    seconds = time.perf_counter() - started
    np.savez(work / f"analysis_{chunk:03d}_of_{chunks:03d}.npz", frames=result.frames,
             parameters=result.parameters, psnr_db=result.psnr_db, seconds=seconds,
             prior=prior, iterations=iterations)
    return (stop - start) / seconds


def load_analysis(work):
    parts = sorted(work.glob("analysis_*_of_*.npz"))
    frames, parameters, psnr, seconds = [], [], [], 0.0
    for part in parts:
        with np.load(part) as data:
            frames.append(data["frames"]), parameters.append(data["parameters"]), psnr.append(data["psnr_db"])
            seconds += float(data["seconds"])
    frames = np.concatenate(frames)
    order = np.argsort(frames)
    return frames[order], np.concatenate(parameters)[order], np.concatenate(psnr)[order], seconds


def synthesis_speed(model, parameters, threads):
    import numba
    numba.set_num_threads(threads)
    alpha, beta = model.split(parameters[0])
    warp.synthesize(model, alpha, beta)
    started = time.perf_counter()
    for row in parameters:
        alpha, beta = model.split(row)
        warp.synthesize(model, alpha, beta)
    fps = len(parameters) / (time.perf_counter() - started)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return fps


def trained_models(parameters, labels, masks, sets):
    """Phoneme models as the mmm_train rule makes them, with the workflow's default trajectory settings."""
    settings = TrajectorySettings()
    models = phoneme_models(parameters[masks["train"]], labels[masks["train"]], settings)
    tune = [(labels[a:b], parameters[a:b]) for a, b in sets["tune"]]
    started = time.perf_counter()
    trained, report = trajectory.train(models, tune, **training_options(settings))
    return models, trained, report, time.perf_counter() - started


def held_out_sentences(model):
    """Per demo held-out sentence: its true crops and points in the corpus's stabilized frame, its true phones,
    its aligned frame phones; and the reference points in crop pixels."""
    motion = np.load(RESULTS / "corpus" / "head_motion.npz")
    info = json.loads((RESULTS / "corpus" / "info.json").read_text())
    reference = mouth_metrics.to_analysis_pixels(load_points(RESULTS / "demo" / "points.json"),
                                                 info["source_size"], info["analysis_size"])
    template = next(iter(VideoReader(RESULTS / "corpus" / "stabilized.mkv")))[2]
    sentences = {}
    for utterance in sorted(p.name for p in (RESULTS / "speech").glob("heldout*")):
        truth = dict(np.load(RESULTS / "demo" / "truth" / "heldout" / f"{utterance}.npz"))
        crops, points = mouth_metrics.true_render_in_crop(truth, RESULTS / "demo" / "heldout" / utterance / "video.mp4",
                                                          template, motion["mask"], model.mouth_box, reference)
        sentences[utterance] = (crops, points, truth["frame_phone"],
                                read_frame_labels(RESULTS / "speech" / utterance / "frame_phones.tsv"))
    return sentences, reference - model.mouth_box[:2]


def stage_evaluate(work):
    labels = read_frame_labels(RESULTS / "corpus" / "frame_phones.tsv")
    masks, sets = phones.corpus_split(labels)
    build = json.loads((work / "build.json").read_text())
    model = morphable.load_model(work / "model.npz")
    frames, parameters, psnr, analysis_seconds = load_analysis(work)
    if len(frames) != len(labels):
        raise SystemExit(f"analysis covers {len(frames)} of {len(labels)} frames; run every chunk first")
    width, height = model.size
    figures = {"build_s": round(build["build_s"], 2), "corpus_frames": int(len(labels)),
               "train_frames": int(masks["train"].sum()), "test_frames": int(masks["test"].sum()),
               "prototypes": model.prototype_count, "flow_kinds": build["info"]["flow_kinds"],
               "mouth_crop": f"{width}x{height} of the 320x240 analysis frame",
               "analysis_fps_one_process": round(len(frames) / analysis_seconds, 2)}
    for name in ("train", "test"):
        values = psnr[masks[name]]
        figures[f"analysis_psnr_db_{name}_mean"] = round(float(values.mean()), 2)
        figures[f"analysis_psnr_db_{name}_p05"] = round(float(np.percentile(values, 5)), 2)
    figures["synthesis_fps_1_thread"] = round(synthesis_speed(model, parameters[:300], 1), 1)
    figures["synthesis_fps_2_threads"] = round(synthesis_speed(model, parameters[:300], 2), 1)

    models, trained, report, training_s = trained_models(parameters, labels, masks, sets)
    figures["training_s"] = round(training_s, 2)
    figures["training"] = {key: round(value, 5) if isinstance(value, float) else value
                           for key, value in report.items()}
    test = [(labels[a:b], parameters[a:b]) for a, b in sets["test"]]
    count = sum(len(l) for l, _ in test) * models.dimensions
    for name, candidate in (("untrained", models), ("trained", trained)):
        loss = trajectory.trajectory_loss(candidate, test, with_gradient=False)[0]
        figures[f"trajectory_test_nrmse_{name}"] = round(float(np.sqrt(loss / count)), 4)
    prototypes = model.prototype_parameters()
    error = sum(float(np.sum(((trajectory.viseme_lookup(trained, prototypes, l) - z) / trained.scale) ** 2))
                for l, z in test)
    figures["trajectory_test_nrmse_viseme_lookup"] = round(float(np.sqrt(error / count)), 4)

    makers = {"trajectory": lambda l: trajectory.synthesize_trajectory(trained, l),
              "viseme_lookup": lambda l: trajectory.viseme_lookup(trained, prototypes, l)}
    sentences, reference = held_out_sentences(model)
    per_sentence = []
    for utterance, (crops, points, true_phones, frame_phones) in sentences.items():
        row = {}
        for name, make in makers.items():
            trajectory_parameters = make(frame_phones)
            synthesized = np.stack([np.clip(image, 0, 1) for image in
                                    warp.synthesize_sequence(model, trajectory_parameters)])
            measured = mouth_metrics.sequence_metrics(model, synthesized, model.split(trajectory_parameters)[0],
                                                      crops, points, reference, true_phones)
            row["frames"], row["closures"] = measured.pop("frames"), measured.pop("closures")
            row.update({f"{name}_{key}": value for key, value in measured.items()})
        per_sentence.append(row)
        figures.update({f"heldout_{utterance}_{key}": round(value, 4) for key, value in row.items()})
    figures.update({f"heldout_{key}": round(value, 4) if isinstance(value, float) else value
                    for key, value in mouth_metrics.summarize(per_sentence).items()})
    figures["blas_threads"] = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    return figures


def stage_workflow(run):
    """Seconds of the forced model build (build, analysis chunks, training) by the workflow on 2 cores."""
    command = ["snakemake", "results/mmm/model.npz", "-s", str(ROOT / "Snakefile"), "--directory", str(run),
               "--cores", "2", "--forcerun", "mmm_build"]
    started = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit(result.stderr[-3000:])
    jobs = {}
    for tsv in sorted(Path(run, "results", "benchmarks").glob("mmm_*")):
        for path in ([tsv] if tsv.is_file() else sorted(tsv.glob("*.tsv"))):
            jobs[str(path.relative_to(Path(run, "results", "benchmarks")))] = float(
                path.read_text().splitlines()[1].split("\t")[0])
    return {"workflow_model_build_s": round(seconds, 1), "workflow_model_build_jobs_s": jobs}


def main(argv=None):
    global RESULTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default=str(ROOT), help="the workflow's run folder (holding results/)")
    parser.add_argument("--work", default="/tmp/talkmesh-mmm-benchmark")
    parser.add_argument("--stage", default="all", choices=["build", "analyze", "evaluate", "workflow", "all"])
    parser.add_argument("--chunk", type=int, default=0)
    parser.add_argument("--chunks", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=2, help="analysis LM iterations (the workflow's: 2)")
    parser.add_argument("--prior", type=float, default=1.0, help="analysis prior weight")
    args, rest = parser.parse_known_args(argv)
    if any(argument.startswith("-") for argument in rest):  # names given to benchmarks.run are not for us
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    RESULTS = Path(args.run) / "results"
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    if args.stage == "workflow":
        return write_result("mmm_workflow_build", stage_workflow(Path(args.run)))
    if args.stage in ("build", "all"):
        print(f"build: {stage_build(work):.1f} s")
    if args.stage in ("analyze", "all"):
        print(f"analysis: {stage_analyze(work, args.chunk, args.chunks, args.iterations, args.prior):.2f} frames/s")
    if args.stage in ("evaluate", "all"):
        return write_result("mmm", stage_evaluate(work))


if __name__ == "__main__":
    main()
