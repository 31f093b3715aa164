"""MMM on the demo corpus: build time, synthesis and analysis speed, reconstruction and held-out sentence quality.

Run from the repository root after the workflow has produced ``results/corpus`` and ``results/speech``:

    OPENBLAS_NUM_THREADS=1 python benchmarks/mmm.py [--work DIR] [--stage build|analyze|evaluate|all]

(single-threaded BLAS: the analysis's small products run several times slower multi-threaded on a shared
machine). Writes ``results/benchmarks/mmm.json``. Intermediate files (model, analysed parameters) go to
``--work`` (default ``/tmp/talkmesh-mmm-benchmark``), so the stages can be rerun separately; ``analyze`` can
be split over processes with ``--chunk i --chunks n``.

The corpus is split into sentences at long silences: every fifth sentence (from the third) is the **test**
set, never seen by the model (no prototype, no path node, no phoneme statistics, no training); every fifth
(from the fifth) is the **tuning** set the smoothness and variances are trained on; the rest build the model
and the phoneme means. Figures:

- ``build_s``, ``synthesis_fps`` (1 and 2 numba threads), ``analysis_fps`` (one process);
- ``analysis_psnr_db_test_*``: analysis→synthesis PSNR in the mouth mask on the test frames;
- ``trajectory_*``: synthesized vs analysed trajectories on the test sentences (normalized RMSE);
- ``heldout_*``: the demo's held-out sentences (aligned from audio): synthesized mouth vs the true render,
  brought into the stabilized frame by its true homography (truth read here only), PSNR/SSIM in the mouth
  mask, for the trained trajectory model and the viseme-lookup baseline.
"""
import argparse
import glob
import json
import logging
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.common import write_result  # noqa: E402
from talkmesh import mmm, stabilize, trajectory  # noqa: E402
from talkmesh.corpus import read_frame_labels  # noqa: E402
from talkmesh.io.video import VideoReader, read_frames  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def flow_paths():
    return sorted(glob.glob(str(RESULTS / "corpus" / "flow" / "*.exr")))


def stage_build(work):
    labels = read_frame_labels(RESULTS / "corpus" / "frame_phones.tsv")
    masks, _ = trajectory.corpus_split(labels)
    box = np.load(RESULTS / "corpus" / "head_motion.npz")["mouth_box"]
    started = time.perf_counter()
    model = mmm.build_model(RESULTS / "corpus" / "mouth.mkv", flow_paths(), train_frames=masks["train"],
                            mouth_box=box)
    build_s = time.perf_counter() - started
    model.save(work / "model.npz")
    (work / "build.json").write_text(json.dumps({"build_s": build_s, "info": model.info}, indent=1))
    return build_s


def stage_analyze(work, chunk=0, chunks=1, iterations=2, prior=1.0):
    model = mmm.load_model(work / "model.npz")
    count = VideoReader(RESULTS / "corpus" / "mouth.mkv").frame_count
    start, stop = count * chunk // chunks, count * (chunk + 1) // chunks
    started = time.perf_counter()
    result = mmm.analyze_frames(model, RESULTS / "corpus" / "mouth.mkv", flow_paths(), start, stop,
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
    mmm.synthesize(model, alpha, beta)
    started = time.perf_counter()
    for row in parameters:
        alpha, beta = model.split(row)
        mmm.synthesize(model, alpha, beta)
    fps = len(parameters) / (time.perf_counter() - started)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return fps


def ssim(image, truth, mask):
    """Mean SSIM (grey, 7x7 Gaussian windows) over the mask."""
    a = cv2.cvtColor(np.float32(image), cv2.COLOR_BGR2GRAY).astype(np.float64)
    b = cv2.cvtColor(np.float32(truth), cv2.COLOR_BGR2GRAY).astype(np.float64)
    c1, c2 = 0.01 ** 2, 0.03 ** 2

    def blur(x):
        return cv2.GaussianBlur(x, (7, 7), 1.5)

    mu_a, mu_b = blur(a), blur(b)
    var_a, var_b, cov = blur(a * a) - mu_a ** 2, blur(b * b) - mu_b ** 2, blur(a * b) - mu_a * mu_b
    value = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (var_a + var_b + c2))
    return float(value[mask].mean())


def true_mouth_crops(utterance, box):
    """The true render of a held-out sentence in the corpus's stabilized frame, cropped to the mouth box.

    The true homographies of a recording are relative to its own first frame, and a held-out sentence starts
    in another head pose than the corpus. So its first frame is registered onto the corpus's first
    stabilized frame once (ECC homography on the face outside the mouth box, started from the true feature
    points' homography); every frame is then brought in by its true homography composed with that.
    """
    truth = np.load(RESULTS / "demo" / "truth" / "heldout" / f"{utterance}.npz")
    corpus_truth = np.load(RESULTS / "demo" / "truth" / "corpus.npz")
    size = stabilize.ANALYSIS_SIZE
    full = tuple(int(v) for v in truth["image_size"])
    homographies = stabilize.scale_homographies(truth["homography"], full, size)
    frames = [cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
              for _, _, frame in VideoReader(RESULTS / "demo" / "heldout" / utterance / "video.mp4")]
    template = next(iter(VideoReader(RESULTS / "corpus" / "stabilized.mkv")))[2]
    start, _ = cv2.findHomography(corpus_truth["points"][0], truth["points"][0], 0)
    start = stabilize.scale_homographies(start, full, size)
    mask = np.load(RESULTS / "corpus" / "head_motion.npz")["mask"].astype(np.uint8)
    x0, y0, x1, y1 = (int(v) for v in box)
    mask[y0:y1, x0:x1] = 0
    grey = [cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32) for image in (template, frames[0])]
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
    _, align = cv2.findTransformECC(grey[0], grey[1], start.astype(np.float32), cv2.MOTION_HOMOGRAPHY, criteria,
                                    mask, 3)
    crops = []
    for index, frame in enumerate(frames):
        still = stabilize.stabilize_frame(frame, homographies[index] @ align.astype(np.float64))
        crops.append(mmm.to_float_image(np.ascontiguousarray(stabilize.crop_box(still, box))))
    return crops


def sentence_scores(model, parameters, crops):
    psnr, similarity = [], []
    for row, truth in zip(parameters, crops):
        alpha, beta = model.split(row)
        image = np.clip(mmm.synthesize(model, alpha, beta), 0, 1)
        psnr.append(mmm.psnr_db(image, truth, model.mask))
        similarity.append(ssim(image, truth, model.mask))
    return float(np.mean(psnr)), float(np.mean(similarity))


def stage_evaluate(work):
    labels = read_frame_labels(RESULTS / "corpus" / "frame_phones.tsv")
    masks, sets = trajectory.corpus_split(labels)
    build = json.loads((work / "build.json").read_text())
    model = mmm.load_model(work / "model.npz")
    frames, parameters, psnr, analysis_seconds = load_analysis(work)
    if len(frames) != len(labels):
        raise SystemExit(f"analysis covers {len(frames)} of {len(labels)} frames; run every chunk first")
    figures = {"build_s": round(build["build_s"], 2), "corpus_frames": int(len(labels)),
               "train_frames": int(masks["train"].sum()), "test_frames": int(masks["test"].sum()),
               "prototypes": model.prototype_count, "flow_kinds": build["info"]["flow_kinds"],
               "analysis_fps_one_process": round(len(frames) / analysis_seconds, 2)}
    for name in ("train", "test"):
        values = psnr[masks[name]]
        figures[f"analysis_psnr_db_{name}_mean"] = round(float(values.mean()), 2)
        figures[f"analysis_psnr_db_{name}_p05"] = round(float(np.percentile(values, 5)), 2)
    # start-only (flow projection + texture least squares) on a sample of test frames, for comparison
    sample = np.flatnonzero(masks["test"])[::10]
    crops = read_frames(RESULTS / "corpus" / "mouth.mkv", indices=sample)
    flows = mmm.FlowSource(flow_paths())
    with np.load(sorted(work.glob("analysis_*_of_*.npz"))[0]) as first:
        prior, iterations = float(first["prior"]), int(first["iterations"])
    figures["analysis_prior"], figures["analysis_iterations"] = prior, iterations
    analyzer = mmm._Analyzer(model, prior, 4, 10)
    figures["analysis_psnr_db_test_sample_4_lm_iterations_mean"] = round(float(np.mean(
        [analyzer.fit(crop, flows[index])[1] for crop, index in zip(crops, sample)])), 2)
    figures["synthesis_fps_1_thread"] = round(synthesis_speed(model, parameters[:300], 1), 1)
    figures["synthesis_fps_2_threads"] = round(synthesis_speed(model, parameters[:300], 2), 1)

    # phoneme models from the train sentences, trained on the tune sentences, tested on the test sentences
    models = trajectory.fit_phoneme_models(parameters[masks["train"]], labels[masks["train"]])

    def pairs(spans):
        return [(labels[a:b], parameters[a:b]) for a, b in spans]

    started = time.perf_counter()
    trained, report = trajectory.train(models, pairs(sets["tune"]), validation=pairs(sets["test"]))
    figures["training_s"] = round(time.perf_counter() - started, 2)
    figures["training"] = {key: round(value, 5) if isinstance(value, float) else value
                           for key, value in report.items()}
    frames_total = sum(b - a for a, b in sets["test"]) * model.dimensions
    for name, candidate in (("untrained", models), ("trained", trained)):
        loss = trajectory.trajectory_loss(candidate, pairs(sets["test"]), with_gradient=False)[0]
        figures[f"trajectory_test_nrmse_{name}"] = round(float(np.sqrt(loss / frames_total)), 4)
    prototypes = model.prototype_parameters()
    error = 0.0
    for labels_, z in pairs(sets["test"]):
        error += float(np.sum(((trajectory.viseme_lookup(trained, prototypes, labels_) - z) / trained.scale) ** 2))
    figures["trajectory_test_nrmse_viseme_lookup"] = round(float(np.sqrt(error / frames_total)), 4)
    # image level on the corpus test sentences: trajectory synthesis vs the real frames
    test_frames = np.flatnonzero(masks["test"])
    test_crops = [mmm.to_float_image(c) for c in read_frames(RESULTS / "corpus" / "mouth.mkv", indices=test_frames)]
    crop_of = dict(zip(test_frames.tolist(), test_crops))
    for name, make in (("trajectory", lambda l: trajectory.synthesize_trajectory(trained, l)),
                       ("viseme_lookup", lambda l: trajectory.viseme_lookup(trained, prototypes, l))):
        scores = []
        for a, b in sets["test"]:
            scores.append(sentence_scores(model, make(labels[a:b]), [crop_of[i] for i in range(a, b)]))
        figures[f"corpus_test_{name}_psnr_db"] = round(float(np.mean([s[0] for s in scores])), 2)
        figures[f"corpus_test_{name}_ssim"] = round(float(np.mean([s[1] for s in scores])), 4)

    # the demo's held-out sentences
    for utterance in sorted(p.name for p in (RESULTS / "speech").glob("heldout*")):
        utterance_labels = read_frame_labels(RESULTS / "speech" / utterance / "frame_phones.tsv")
        crops = true_mouth_crops(utterance, model.mouth_box)
        count = min(len(crops), len(utterance_labels))
        for name, make in (("trajectory", lambda l: trajectory.synthesize_trajectory(trained, l)),
                           ("viseme_lookup", lambda l: trajectory.viseme_lookup(trained, prototypes, l))):
            value_psnr, value_ssim = sentence_scores(model, make(utterance_labels[:count]), crops[:count])
            figures[f"heldout_{utterance}_{name}_psnr_db"] = round(value_psnr, 2)
            figures[f"heldout_{utterance}_{name}_ssim"] = round(value_ssim, 4)
    for name in ("trajectory", "viseme_lookup"):
        for measure in ("psnr_db", "ssim"):
            values = [v for k, v in figures.items() if k.startswith("heldout_heldout") and k.endswith(
                f"_{name}_{measure}")]
            if values:
                figures[f"heldout_mean_{name}_{measure}"] = round(float(np.mean(values)), 4)
    figures["blas_threads"] = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    return figures


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", default="/tmp/talkmesh-mmm-benchmark")
    parser.add_argument("--stage", default="all", choices=["build", "analyze", "evaluate", "all"])
    parser.add_argument("--chunk", type=int, default=0)
    parser.add_argument("--chunks", type=int, default=1)
    parser.add_argument("--iterations", type=int, default=2, help="analysis LM iterations")
    parser.add_argument("--prior", type=float, default=1.0, help="analysis prior weight")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    if args.stage in ("build", "all"):
        print(f"build: {stage_build(work):.1f} s")
    if args.stage in ("analyze", "all"):
        print(f"analysis: {stage_analyze(work, args.chunk, args.chunks, args.iterations, args.prior):.2f} frames/s")
    if args.stage in ("evaluate", "all"):
        return write_result("mmm", stage_evaluate(work))


if __name__ == "__main__":
    main()
