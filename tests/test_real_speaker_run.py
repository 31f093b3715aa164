"""A few clips of the real-speaker preset through the whole workflow (presets/grid_s1.yaml, cut down): GRID
speaker s1's takes as the corpus, one unseen clip as utterance and drive video, some ICT Face Model expressions as
the example meshes; the real-speaker measures are computed and hold for what a small corpus can show."""
import json
import subprocess

import pytest
import yaml

from conftest import real_data

TRAIN = ["bbaf3s", "bbbm2p", "bbir9a", "bgaa9a", "bgbh7a", "bginzn"]
TEST = "bbas2p"  # one of the preset's test sentences
EXPRESSIONS = ["jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R",
               "mouthStretch_L", "mouthStretch_R", "mouthRollLower", "mouthRollUpper", "eyeBlink_L", "eyeBlink_R"]


@pytest.fixture(scope="module")
def grid_run(repo_root, tmp_path_factory):
    grid, ict = real_data("video", "grid_s1"), real_data("meshes", "ict-facekit")
    preset = yaml.safe_load((repo_root / "presets/grid_s1.yaml").read_text())
    assert preset["utterances"][TEST]["transcript"].endswith(f"align/{TEST}.align")
    config = {
        "corpus": {"video": [str(grid / "video" / f"{name}.mpg") for name in TRAIN], "transcript": str(grid / "align")},
        "meshes": {"examples": [str(ict / "generic_neutral_mesh.obj")]
                   + [str(ict / "expressions" / f"{name}.obj") for name in EXPRESSIONS],
                   "reference": "generic_neutral_mesh", "simplify_to": 1500},
        "stabilize": {"size": [360, 288]}, "mmm": {"prototypes": 16, "analysis_chunks": 2}, "flow": {"chunks": 2},
        "utterances": {TEST: {"audio": str(grid / "video" / f"{TEST}.mpg"),
                              "transcript": str(grid / "align" / f"{TEST}.align")}},
        "drive": {TEST: {"video": str(grid / "video" / f"{TEST}.mpg"), "points": None}},
        "export": {"usd": False, "glb": True, "arkit_csv": False, "timeline": False, "preview": False},
        "align": {"corpus_speaker": True},  # as the preset; six takes are too few to check his phone models on
        "meshik": preset["meshik"],  # his video's drive settings, as the preset
    }
    folder = tmp_path_factory.mktemp("grid_run")
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    result = subprocess.run(["snakemake", "-s", str(repo_root / "Snakefile"), "--directory", str(folder), "--cores", "2",
                             "--configfile", str(folder / "config.yaml")], capture_output=True, text=True, timeout=1500)
    assert result.returncode == 0, result.stderr[-3000:]
    return folder / "results"


@pytest.mark.data
def test_a_few_grid_takes_give_a_real_speaker_s_measures(grid_run):
    stabilize = json.loads((grid_run / "metrics/stabilize.json").read_text())
    assert stabilize["clips"] == len(TRAIN) and stabilize["diverged_frames"] == 0
    assert stabilize["rigid_jitter_stabilized_px"] < 0.3  # the bar, with the instrument's noise below it
    assert stabilize["jitter_instrument_noise_px"] < 0.1
    assert stabilize["rigid_jitter_stabilized_px"] < stabilize["rigid_jitter_unstabilized_px"]
    align = json.loads((grid_run / "metrics/align.json").read_text())
    assert align["clips"] == len(TRAIN) and align["inner_word_boundaries_within_40ms"] > 0.7
    # his phone models were trained, but with no takes to check them on, the utterance keeps pocketsphinx's timing
    assert align["speaker_aligner_validation_within_40ms"] is None
    assert "fewer than 10 takes" in (grid_run / "logs/speaker_aligner.log").read_text()
    assert "keeping pocketsphinx's alignment" in (grid_run / f"logs/align_utterance/{TEST}.log").read_text()
    real = json.loads((grid_run / "metrics/real_speaker.json").read_text())
    assert real["sentences"] == 1 and real["frames"] == 75
    assert real["drive_opening_correlation"] > 0.7  # the drive path follows his lips
    assert real["track_landmark_distance_percent_iod"] < 6  # the detector itself is 3.1% from points by eye
    # the sentence's words came from its .align file, whose timing then measures its alignment
    assert real["alignment_word_boundaries"] == 12 and real["alignment_word_boundaries_within_40ms"] > 0.7
    # its video, brought into the corpus's frame as the stabilize stage brings in a take, lies on the synthesized
    # mouth (an ECC registration that diverged showed a cheek: 48 % of the mouth width, 16 dB)
    assert real["synthesized_lip_landmark_error_percent"] < 10 and real["synthesized_mouth_psnr_db"] > 20
    assert (grid_run / f"drive/{TEST}/animation.glb").is_file() and (grid_run / f"speech/{TEST}/animation.glb").is_file()
