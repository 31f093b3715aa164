"""Figures and tables of the report (``snakemake --report``): what each stage made, as pictures a person can judge.

Every function reads workflow artifacts and writes one PNG (or HTML table), atomically. Only the metric tables
show figures measured against the demo's truth; no figure reads the truth itself.
"""
import html
import json
import logging
from pathlib import Path

import numpy as np

from talkmesh.io.atomic import atomic_path

log = logging.getLogger("talkmesh")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.spines.top": False, "axes.spines.right": False})
    return plt


def _save(figure, path):
    plt = _pyplot()
    with atomic_path(path) as temporary:
        figure.savefig(temporary, dpi=110, bbox_inches="tight")
    plt.close(figure)


def _rgb(image_bgr):
    return np.ascontiguousarray(np.asarray(image_bgr)[..., ::-1])


def plot_alignment(audio_path, textgrid_path, out_path):
    """The utterance's waveform under its word and phone tiers (one PNG)."""
    from talkmesh.io.audio import read_audio
    from talkmesh.io.textgrid import SILENCE, read_textgrid

    plt = _pyplot()
    samples, rate = read_audio(audio_path)
    alignment = read_textgrid(textgrid_path)
    figure, (wave, words, phones) = plt.subplots(3, 1, figsize=(10, 3.2), sharex=True,
                                                 gridspec_kw={"height_ratios": [3, 1, 1]})
    time_s = np.arange(len(samples)) / rate
    wave.plot(time_s, samples, linewidth=0.4, color="#355")
    wave.set_ylabel("audio")
    wave.set_yticks([])
    for axis, segments, colour in ((words, alignment.words, "#cde"), (phones, alignment.phones, "#edc")):
        for segment in segments:
            silent = segment.label in (SILENCE, "sil", "<sil>", "")
            axis.axvspan(segment.start_s, segment.end_s, color="#eee" if silent else colour, ec="#888", lw=0.5)
            axis.text(0.5 * (segment.start_s + segment.end_s), 0.5, "" if silent else segment.label, ha="center",
                      va="center", fontsize=7 if axis is phones else 8, clip_on=True)
        axis.set_yticks([])
        for side in ("left", "bottom"):
            axis.spines[side].set_visible(False)
    words.set_ylabel("words", rotation=0, ha="right", va="center")
    phones.set_ylabel("phones", rotation=0, ha="right", va="center")
    phones.set_xlabel("time (s)")
    phones.set_xlim(0, max(alignment.duration_s, time_s[-1] if len(time_s) else 0))
    _save(figure, out_path)


def plot_mmm(morphable_path, prototypes_path, spectra_path):
    """The MMM's prototype mouths (a grid of images, PNG) and its shape and texture PCA spectra (PNG)."""
    plt = _pyplot()
    with np.load(morphable_path) as model:
        images = np.asarray(model["prototype_images"], dtype=np.float32)
        frames = np.asarray(model["prototype_frames"])
        shape_scale, texture_scale = np.asarray(model["shape_scale"]), np.asarray(model["texture_scale"])
    columns = int(np.ceil(np.sqrt(len(images) * 1.5)))
    rows = int(np.ceil(len(images) / columns))
    height, width = images.shape[1:3]
    figure, axes = plt.subplots(rows, columns, figsize=(columns * 1.6, rows * 1.6 * height / width + 0.3))
    for index, axis in enumerate(np.atleast_1d(axes).ravel()):
        axis.axis("off")
        if index < len(images):
            axis.imshow(np.clip(_rgb(images[index]), 0, 1))
            axis.set_title(f"frame {int(frames[index])}", fontsize=7)
    _save(figure, prototypes_path)

    figure, axes = plt.subplots(1, 2, figsize=(8, 2.8))
    for axis, scale, name in ((axes[0], shape_scale, "shape (flow)"), (axes[1], texture_scale, "texture")):
        variance = scale ** 2
        axis.bar(np.arange(1, len(scale) + 1), variance / variance.sum(), color="#579")
        axis.plot(np.arange(1, len(scale) + 1), np.cumsum(variance) / variance.sum(), "o-", color="#c63", ms=3)
        axis.set_title(f"{name} PCA over the prototypes")
        axis.set_xlabel("principal component")
        axis.set_ylim(0, 1.02)
    axes[0].set_ylabel("share of variance (bars), cumulative (line)")
    _save(figure, spectra_path)


def plot_trajectory(model_path, labels_path, out_path, parameters_path=None, dimensions=3):
    """An utterance's MMM trajectory against its per-frame phoneme targets (mean and one standard deviation),
    the first ``dimensions`` coordinates, with the phone labels along the top (PNG).

    ``parameters_path`` is the trajectory the mouth was synthesized from (``mmm_parameters.npz``, ``parameters
    (T, d)``); without it the trajectory is synthesized here from the phoneme models.
    """
    from talkmesh.corpus.digitize import read_frame_labels
    from talkmesh.mmm import phones as phone_labels
    from talkmesh.mmm import trajectory

    plt = _pyplot()
    with np.load(model_path) as arrays:
        models = trajectory.PhonemeModels.from_arrays(arrays, source=str(model_path))
    labels = read_frame_labels(labels_path)
    if parameters_path is not None:
        with np.load(parameters_path) as written:
            path = np.asarray(written["parameters"], dtype=np.float64)
    else:
        path = trajectory.synthesize_trajectory(models, labels)
    means, variances, _ = models.targets(labels)
    count = min(dimensions, path.shape[1])
    figure, axes = plt.subplots(count, 1, figsize=(10, 1.6 * count + 0.6), sharex=True, squeeze=False)
    frame = np.arange(len(labels))
    for row, axis in enumerate(axes[:, 0]):
        spread = np.sqrt(variances[:, row])
        axis.fill_between(frame, means[:, row] - spread, means[:, row] + spread, step="mid", color="#dde6f0",
                          label="target ± 1 sd")
        axis.step(frame, means[:, row], where="mid", color="#579", lw=0.8, label="phoneme target")
        axis.plot(frame, path[:, row], color="#c63", lw=1.4, label="trajectory")
        axis.set_ylabel(f"coordinate {row + 1}")
    top = axes[0, 0]
    for label, start, stop in phone_labels.segments(labels):
        top.text(0.5 * (start + stop - 1), 1.02, str(label), transform=top.get_xaxis_transform(), ha="center",
                 fontsize=6, clip_on=False)
    top.legend(loc="upper right", fontsize=7, ncol=3, frameon=False, bbox_to_anchor=(1, 1.35))
    axes[-1, 0].set_xlabel("video frame")
    _save(figure, out_path)


def spread_frames(frame_count, count=4):
    """``count`` frame indices spread over a clip, first and last included."""
    return sorted({int(round(value)) for value in np.linspace(0, frame_count - 1, min(count, frame_count))})


def plot_tracking(video_path, track_path, out_path, count=4):
    """Frames spread over a clip with their 48 tracked points drawn (PNG strip)."""
    from talkmesh.io.video import read_frames
    from talkmesh.report.preview import draw_points

    plt = _pyplot()
    with np.load(track_path) as track:
        points = np.asarray(track["points"])
    picks = spread_frames(len(points), count)
    frames = read_frames(video_path, picks)
    figure, axes = plt.subplots(1, len(picks), figsize=(2.6 * len(picks), 2.6 * frames.shape[1] / frames.shape[2]))
    for axis, frame, index in zip(np.atleast_1d(axes), frames, picks):
        axis.imshow(_rgb(draw_points(frame.copy(), points[index], 1.0)))
        axis.set_title(f"frame {index}", fontsize=8)
        axis.axis("off")
    _save(figure, out_path)


def plot_mesh_stills(meshes, out_path, count=4, size=320):
    """The animated mesh at frames spread over the clip, rendered shaded from the front and at three quarters
    (PNG, two rows)."""
    from talkmesh.io.ply import read_ply
    from talkmesh.io.usd import list_mesh_frames
    from talkmesh.report.preview import MeshViews

    plt = _pyplot()
    paths = list_mesh_frames(meshes)
    picks = spread_frames(len(paths), count)
    first, faces = read_ply(paths[0])
    views = MeshViews(first, faces, (size, size), supersample=2)
    figure, axes = plt.subplots(2, len(picks), figsize=(2.4 * len(picks), 4.8), squeeze=False)
    for column, index in enumerate(picks):
        for row, image in enumerate(views.render(read_ply(paths[index])[0])):
            axes[row, column].imshow(_rgb(image))
            axes[row, column].axis("off")
        axes[0, column].set_title(f"frame {index}", fontsize=8)
    _save(figure, out_path)


def write_metrics_table(json_paths, out_path, title="Measures of this run"):
    """One HTML page with a table per metrics file (name, value), in the order given."""
    sections = []
    for path in json_paths:
        figures = json.loads(Path(path).read_text())
        rows = "".join(f"<tr><td>{html.escape(str(name))}</td><td>{_format(value)}</td></tr>"
                       for name, value in figures.items())
        sections.append(f"<h3>{html.escape(_label(path))}</h3><table><tr><th>measure</th><th>value</th></tr>"
                        f"{rows}</table>")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
            "body{font-family:sans-serif;font-size:13px} table{border-collapse:collapse;margin-bottom:1em}"
            "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left} td:last-child{text-align:right}"
            f"</style></head><body><h2>{html.escape(title)}</h2>{''.join(sections)}</body></html>\n")
    with atomic_path(out_path) as temporary:
        temporary.write_text(page, encoding="utf-8")


def _label(path):
    path = Path(path)
    return path.stem if path.parent.name == "metrics" else f"{path.parent.parent.name}/{path.parent.name} {path.stem}"


def _format(value):
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def plot_benchmarks(benchmark_folder, out_path):
    """Wall time of every rule's jobs from Snakemake's ``benchmark:`` files, summed per rule (PNG).

    Returns
    -------
    dict
        ``rule: (jobs, seconds)``.
    """
    plt = _pyplot()
    totals = {}
    for path in sorted(Path(benchmark_folder).rglob("*.tsv")):
        rule = path.parent.name if path.parent != Path(benchmark_folder) else path.stem
        lines = path.read_text().splitlines()
        if len(lines) < 2:
            continue
        header, values = lines[0].split("\t"), lines[1].split("\t")
        seconds = float(values[header.index("s")])
        count, total = totals.get(rule, (0, 0.0))
        totals[rule] = (count + 1, total + seconds)
    if not totals:
        raise FileNotFoundError(f"{benchmark_folder}: no Snakemake benchmark files")
    names = sorted(totals, key=lambda name: totals[name][1])
    figure, axis = plt.subplots(figsize=(8, 0.22 * len(names) + 0.8))
    axis.barh(names, [totals[name][1] for name in names], color="#579")
    for row, name in enumerate(names):
        count, total = totals[name]
        axis.text(total, row, f" {total:.1f} s ({count} job{'s' * (count > 1)})", va="center", fontsize=7)
    axis.set_xlabel("wall time, all jobs of the rule (s)")
    axis.tick_params(axis="y", labelsize=7)
    _save(figure, out_path)
    return totals
