"""The progress helper every frame loop reports through: frames done of total, rate, time left."""
from talkmesh.core.progress import Progress, to_log


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_progress_reports_done_of_total_rate_and_time_left_every_few_seconds(tmp_path, capsys):
    clock = Clock()
    with to_log(tmp_path / "job.log"):
        progress = Progress("render", total=100, every_s=5.0, clock=clock)
        for _ in range(100):
            clock.now += 0.125  # 8 frames/s
            progress.update()
        progress.close()
    lines = (tmp_path / "job.log").read_text().splitlines()
    assert len(lines) == 2 + 1  # at 5 s and 10 s, then the close
    assert lines[0].endswith("render: 40/100 frames, 8.0 frames/s, 8 s left")
    assert lines[-1].endswith("render: 100/100 frames in 12.5 s (8.0 frames/s)")
    assert "render: 40/100 frames" in capsys.readouterr().err  # the terminal sees it too


def test_progress_without_a_total_reports_no_time_left():
    clock = Clock()
    progress = Progress("track", total=0, clock=clock)
    clock.now = 2.0
    progress.update(10)
    assert progress.message() == "track: 10 frames, 5.0 frames/s"
