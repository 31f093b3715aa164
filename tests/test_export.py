"""Blendshape-weight fitting, ARKit CSV curves and the phoneme/viseme timeline."""
import csv
import json

import numpy as np
import pytest
import scipy.optimize

from talkmesh.core.errors import InputError
from talkmesh.export.arkit import (
    ARKIT_NAMES,
    LIVE_LINK_COLUMNS,
    arkit_columns,
    live_link_timecode,
    match_arkit_names,
    write_arkit_csv,
    write_live_link_csv,
)
from talkmesh.export.blendshapes import blendshape_basis, fit_blend_weights, summarize_fit_error
from talkmesh.export.timeline import ARPABET_TO_VISEME, VISEMES, build_timeline, write_timeline
from talkmesh.io.ply import write_ply
from talkmesh.io.textgrid import Alignment, Segment, read_textgrid


def random_basis(seed=0, vertex_count=300, shape_count=8):
    rng = np.random.default_rng(seed)
    neutral = rng.normal(size=(vertex_count, 3))
    offsets = rng.normal(scale=0.3, size=(shape_count, vertex_count, 3))
    return rng, neutral, offsets


def test_fit_recovers_known_weights_exactly():
    rng, neutral, offsets = random_basis()
    truth = rng.uniform(0, 1, size=(20, len(offsets)))
    truth[::3, 2] = 0.0       # weights at the bounds, as in real animation
    truth[1::4, 5] = 1.0
    meshes = neutral + np.einsum("tk,knd->tnd", truth, offsets)
    weights, fit_error = fit_blend_weights(meshes, neutral, offsets)
    np.testing.assert_allclose(weights, truth, atol=1e-9)
    assert fit_error["max"].max() < 1e-9
    assert fit_error.shape == (20,)


def test_fit_matches_scipy_bounded_least_squares_on_meshes_outside_the_span():
    rng, neutral, offsets = random_basis(seed=1)
    offsets[3] = 0.7 * offsets[1] + 0.3 * offsets[0]     # nearly dependent shapes
    offsets[3] += rng.normal(scale=1e-3, size=offsets[3].shape)
    weights_in = rng.uniform(-0.5, 1.5, size=(15, len(offsets)))  # pushes many weights onto the bounds
    meshes = neutral + np.einsum("tk,knd->tnd", weights_in, offsets) + rng.normal(scale=0.05, size=(15, *neutral.shape))
    weights, fit_error = fit_blend_weights(meshes, neutral, offsets)
    basis = offsets.reshape(len(offsets), -1).T
    for frame in range(15):
        target = (meshes[frame] - neutral).ravel()
        reference = scipy.optimize.lsq_linear(basis, target, bounds=(0, 1), method="bvls").x
        cost, reference_cost = (np.sum((basis @ w - target) ** 2) for w in (weights[frame], reference))
        assert cost <= reference_cost * (1 + 1e-9)
        distance = np.linalg.norm((basis @ weights[frame] - target).reshape(-1, 3), axis=1)
        assert fit_error["max"][frame] == pytest.approx(distance.max())
        assert fit_error["mean"][frame] == pytest.approx(distance.mean())
    assert (weights >= 0).all() and (weights <= 1).all()
    assert ((weights == 0) | (weights == 1)).sum() > 10
    summary = summarize_fit_error(fit_error)
    assert summary["fit_error_max"] == pytest.approx(fit_error["max"].max())


def test_fit_reads_a_folder_and_names_a_bad_frame(tmp_path):
    rng, neutral, offsets = random_basis(vertex_count=30, shape_count=3)
    faces = np.array([[0, 1, 2], [2, 3, 4]])
    for frame in range(3):
        write_ply(tmp_path / f"{frame:06d}.ply", neutral + 0.5 * offsets[frame], faces)
    weights, _ = fit_blend_weights(tmp_path, neutral, offsets)
    np.testing.assert_allclose(weights, 0.5 * np.eye(3), atol=1e-6)   # PLY stores float32
    write_ply(tmp_path / "000001.ply", neutral[:-1], faces)
    with pytest.raises(InputError, match="000001.ply: has 29 vertices"):
        fit_blend_weights(tmp_path, neutral, offsets)


def test_blendshape_basis_drops_the_neutral():
    vertices = np.arange(3 * 4 * 3, dtype=float).reshape(3, 4, 3)
    basis = blendshape_basis(["jawOpen", "neutral", "eyeBlink_L"], vertices, [[0, 1, 2]], reference=1)
    assert basis.names == ("jawOpen", "eyeBlink_L")
    np.testing.assert_array_equal(basis.offsets[0], vertices[0] - vertices[1])


def test_arkit_names_are_the_52_in_live_link_face_order():
    assert len(ARKIT_NAMES) == len(set(ARKIT_NAMES)) == 52
    assert LIVE_LINK_COLUMNS[:3] == ("EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft")
    assert LIVE_LINK_COLUMNS[14:18] == ("JawForward", "JawRight", "JawLeft", "JawOpen")
    assert LIVE_LINK_COLUMNS[-1] == "TongueOut"
    assert "MouthUpperUpRight" in LIVE_LINK_COLUMNS and "BrowInnerUp" in LIVE_LINK_COLUMNS


def test_arkit_matching_merges_ict_halves_and_skips_others():
    names = ["jawOpen", "EyeBlinkLeft", "browInnerUp_L", "browInnerUp_R", "neutral", "mouthLeft"]
    matrix = match_arkit_names(names)
    assert matrix[ARKIT_NAMES.index("jawOpen"), 0] == 1
    assert matrix[ARKIT_NAMES.index("eyeBlink_L"), 1] == 1
    assert matrix[ARKIT_NAMES.index("browInnerUp"), 2:4].tolist() == [0.5, 0.5]
    assert matrix[ARKIT_NAMES.index("mouthLeft"), 5] == 1
    assert matrix[:, 4].sum() == 0


def test_live_link_csv_header_rows_and_values(tmp_path):
    names = ["jawOpen", "mouthSmile_L", "cheekPuff_L", "cheekPuff_R"]
    weights = np.array([[0.0, 0.25, 0.2, 0.4], [1.0, 1.2, 0.0, 0.0], [0.5, -0.1, 1.0, 1.0]])
    path = tmp_path / "take.csv"
    assert write_live_link_csv(path, weights, names, fps=30000 / 1001) == 3
    rows = list(csv.reader(path.open()))
    header = rows[0]
    assert header[:4] == ["Timecode", "BlendShapeCount", "EyeBlinkLeft", "EyeLookDownLeft"]
    assert len(header) == 2 + 52 + 9 and header[-1] == "RightEyeRoll"
    assert len(rows) == 1 + 3 and all(len(row) == len(header) for row in rows)
    table = [dict(zip(header, row)) for row in rows[1:]]
    assert [row["Timecode"] for row in table] == ["00:00:00:00.000", "00:00:00:01.000", "00:00:00:02.000"]
    assert table[0]["BlendShapeCount"] == "61"
    assert [float(row["JawOpen"]) for row in table] == [0.0, 1.0, 0.5]
    assert [float(row["MouthSmileLeft"]) for row in table] == [0.25, 1.0, 0.0]   # clipped to [0, 1]
    assert float(table[0]["CheekPuff"]) == pytest.approx(0.3)
    assert float(table[2]["EyeBlinkLeft"]) == 0.0 and float(table[2]["HeadYaw"]) == 0.0


def test_arkit_csv_has_one_column_per_arkit_named_example_in_live_link_order(tmp_path):
    names = ["neutralish", "mouthSmile_L", "cheekPuff_R", "jawOpen", "cheekPuff_L", "EyeBlinkLeft", "cheekRaiser_L"]
    weights = np.array([[0.9, 0.25, 0.4, 0.0, 0.2, 0.5, 0.7], [0.9, 1.2, 0.0, 1.0, 0.0, -0.2, 0.7]])
    path = tmp_path / "take.csv"
    assert write_arkit_csv(path, weights, names, fps=25) == 5
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["Timecode", "BlendShapeCount", "EyeBlinkLeft", "JawOpen", "MouthSmileLeft", "CheekPuffLeft",
                       "CheekPuffRight"]
    table = [dict(zip(rows[0], row)) for row in rows[1:]]
    assert [row["BlendShapeCount"] for row in table] == ["5", "5"]
    assert [float(row["CheekPuffLeft"]) for row in table] == [0.2, 0.0]
    assert [float(row["CheekPuffRight"]) for row in table] == [0.4, 0.0]
    assert [float(row["MouthSmileLeft"]) for row in table] == [0.25, 1.0]   # clipped to [0, 1]
    assert [float(row["EyeBlinkLeft"]) for row in table] == [0.5, 0.0]


def test_arkit_columns_refuse_two_meshes_of_one_shape():
    with pytest.raises(InputError, match="both name the ARKit shape EyeBlinkLeft"):
        arkit_columns(["eyeBlink_L", "EyeBlinkLeft"])


@pytest.mark.data
def test_the_ict_face_model_gives_the_53_arkit_columns():
    from conftest import data_root

    if data_root() is None:
        pytest.skip("no real data (TALKMESH_DATA)")
    folder = data_root() / "meshes/ict-facekit"
    names = sorted(path.stem for path in (folder / "expressions").glob("*.obj"))
    listed = json.loads((folder / "vertex_indices.json").read_text())["expressions"]
    columns = arkit_columns(names)
    assert len(columns) == len(listed) == 53
    assert {names[index] for _, index in columns} == set(listed)  # the 4 others: cheekRaiser, PupilDilate
    assert [column for column, _ in columns][:3] == ["EyeBlinkLeft", "EyeLookDownLeft", "EyeLookInLeft"]
    assert "BrowInnerUpLeft" in dict(columns) and "TongueOut" not in dict(columns)


def test_live_link_timecode_counts_frames_at_the_nominal_rate():
    assert live_link_timecode(29, 30000 / 1001) == "00:00:00:29.000"
    assert live_link_timecode(30, 30000 / 1001) == "00:00:01:00.000"
    assert live_link_timecode(25 * 3661 + 7, 25) == "01:01:01:07.000"


@pytest.mark.parametrize("writer", ["write_arkit_csv", "write_live_link_csv"])
def test_arkit_csv_refuses_rigs_without_arkit_names(tmp_path, writer):
    import talkmesh.export.arkit

    with pytest.raises(InputError, match="meshes.examples: no example is named as an ARKit"):
        getattr(talkmesh.export.arkit, writer)(tmp_path / "take.csv", np.zeros((2, 2)), ["smile", "frown"], fps=30)
    assert not (tmp_path / "take.csv").exists()


def speech_alignment():
    words = [Segment(0.2, 0.5, "bob"), Segment(0.6, 0.9, "she")]
    phones = [Segment(0.2, 0.3, "B"), Segment(0.3, 0.4, "AA"), Segment(0.4, 0.5, "B"),
              Segment(0.6, 0.75, "SH"), Segment(0.75, 0.9, "IY")]
    return Alignment(words=words, phones=phones, duration_s=1.0)


def test_viseme_table_covers_arpabet_with_the_15_visemes():
    arpabet = ("AA AE AH AO AW AY B CH D DH EH ER EY F G HH IH IY JH K L M N NG OW OY P R S SH T TH UH UW V W Y "
               "Z ZH").split()
    assert set(arpabet) <= set(ARPABET_TO_VISEME)
    assert set(ARPABET_TO_VISEME.values()) == set(VISEMES) and len(VISEMES) == 15


def test_timeline_fills_silence_and_merges_visemes(tmp_path):
    timeline = write_timeline(tmp_path / "t.tsv", tmp_path / "t.json", speech_alignment())
    phones = [(item["start_s"], item["end_s"], item["label"]) for item in timeline["phones"]]
    assert phones[0] == (0.0, 0.2, "SIL") and phones[-1] == (0.9, 1.0, "SIL")
    assert [item["label"] for item in timeline["visemes"]] == ["sil", "PP", "aa", "PP", "sil", "CH", "ih", "sil"]
    assert timeline["visemes"][4] == {"start_s": 0.5, "end_s": 0.6, "label": "sil"}

    rows = (tmp_path / "t.tsv").read_text().splitlines()
    assert rows[0] == "tier\tstart_s\tend_s\tlabel"
    assert [row.split("\t")[0] for row in rows[1:]].count("viseme") == 8
    assert rows[1] == "word\t0.200000\t0.500000\tbob"
    document = json.loads((tmp_path / "t.json").read_text())
    assert document["duration_s"] == 1.0 and document["viseme_set"] == list(VISEMES)
    assert document["phones"] == timeline["phones"]


def test_timeline_merges_touching_silences_only():
    alignment = Alignment(words=[], phones=[Segment(0.0, 0.1, "M"), Segment(0.1, 0.2, "B")], duration_s=0.2)
    assert [item["label"] for item in build_timeline(alignment)["visemes"]] == ["PP"]


def test_timeline_names_an_unknown_phone():
    alignment = Alignment(words=[], phones=[Segment(0.0, 0.1, "QX")], duration_s=0.2)
    with pytest.raises(InputError, match="align.TextGrid: phone 'QX'"):
        build_timeline(alignment, where="align.TextGrid")
    assert build_timeline(alignment, viseme_of=lambda phone: "sil")["visemes"][0]["label"] == "sil"


def test_worked_example_timeline_and_csv(tiny_run, tmp_path):
    alignment = read_textgrid(tiny_run / "speech" / "heldout01" / "alignment.TextGrid")
    timeline = write_timeline(tmp_path / "t.tsv", tmp_path / "t.json", alignment)
    assert {item["label"] for item in timeline["visemes"]} <= set(VISEMES)
    assert timeline["visemes"][-1]["end_s"] == pytest.approx(alignment.duration_s)
    with np.load(tiny_run / "meshik" / "examples.npz") as archive:
        names = [str(name) for name in archive["names"] if name != "neutral"]
    assert write_arkit_csv(tmp_path / "take.csv", np.zeros((3, len(names))), names, 30000 / 1001) >= 40


def test_fit_falls_back_to_scipy_bvls_with_the_same_answer(monkeypatch):
    import talkmesh.export.arkit

    rng, neutral, offsets = random_basis(seed=2)
    meshes = neutral + np.einsum("tk,knd->tnd", rng.uniform(-0.5, 1.5, (6, len(offsets))), offsets)
    meshes += rng.normal(scale=0.05, size=meshes.shape)
    fast, _ = fit_blend_weights(meshes, neutral, offsets)
    monkeypatch.setattr(talkmesh.export.blendshapes, "_solve_bounded", lambda *args: None)
    slow, _ = fit_blend_weights(meshes, neutral, offsets)
    np.testing.assert_allclose(fast, slow, atol=1e-7)
