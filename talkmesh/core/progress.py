"""Progress and logging: one helper for every loop over frames, and log redirection for rule scripts."""
import contextlib
import logging
import sys
import time

log = logging.getLogger("talkmesh")


class Progress:
    """Report frames done of total, rate and time left every few seconds.

    Examples
    --------
    >>> progress = Progress("render", total=300)
    >>> for frame in range(300):
    ...     progress.update()
    >>> progress.close()
    """

    def __init__(self, task, total, every_s=5.0, clock=time.monotonic):
        self.task = task
        self.total = int(total)
        self.done = 0
        self.every_s = every_s
        self.clock = clock
        self.start = clock()
        self.last_report = self.start

    def update(self, count=1):
        self.done += count
        now = self.clock()
        if now - self.last_report >= self.every_s:
            self.last_report = now
            log.info(self.message(now))

    def message(self, now=None):
        """``task: done/total frames, rate frames/s, time left``; without a total (0), no time left."""
        elapsed = max((now if now is not None else self.clock()) - self.start, 1e-9)
        rate = self.done / elapsed
        if self.total <= 0:
            return f"{self.task}: {self.done} frames, {rate:.1f} frames/s"
        left = max(self.total - self.done, 0) / rate if rate > 0 else float("inf")
        return f"{self.task}: {self.done}/{self.total} frames, {rate:.1f} frames/s, {left:.0f} s left"

    def close(self):
        """Log the totals: frames done, time taken and the mean rate."""
        elapsed = max(self.clock() - self.start, 1e-9)
        total = f"/{self.total}" if self.total > 0 else ""
        log.info(f"{self.task}: {self.done}{total} frames in {elapsed:.1f} s ({self.done / elapsed:.1f} frames/s)")


@contextlib.contextmanager
def to_log(path):
    """Send talkmesh log records (and warnings) to ``path`` and to stderr while the block runs.

    Any exception is logged with its message before it propagates, so the rule's log tells why it failed.
    """
    handlers = [logging.FileHandler(path, mode="w"), logging.StreamHandler(sys.stderr)]
    formatter = logging.Formatter("%(asctime)s %(levelname)s %(message)s", "%H:%M:%S")
    for handler in handlers:
        handler.setFormatter(formatter)
        log.addHandler(handler)
    previous_level = log.level
    log.setLevel(logging.INFO)
    logging.captureWarnings(True)
    try:
        yield log
    except Exception as error:
        log.error(f"{type(error).__name__}: {error}")
        raise
    finally:
        for handler in handlers:
            log.removeHandler(handler)
            handler.close()
        log.setLevel(previous_level)
