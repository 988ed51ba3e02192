"""The progress of a sweep: a tqdm bar on a terminal, readable log lines elsewhere, nothing when quiet."""

import io

import pytest

from cmsweep.pipeline import progress
from cmsweep.pipeline.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def clock(monkeypatch):
    """A clock the test sets: clock.t seconds."""
    class Clock:
        t = 0.0
    c = Clock()
    monkeypatch.setattr(progress, "monotonic", lambda: c.t)
    return c


def test_log_counts_resumed_instances_as_done_but_not_in_the_rate(clock):
    log = io.StringIO()
    p = Progress(2000, done=1000, stream=log)
    clock.t = 10.0
    p.update(500)                  # a tenth of the 1000 still to do, and more: a line
    clock.t = 11.0
    p.update(50)                   # short of the next tenth, 1 s after the last line: none
    clock.t = 45.0
    p.update(10)                   # 34 s after the last line: a line
    p.close()                      # nothing new since: no line
    assert log.getvalue().splitlines() == [
        "1000/2000 instances, 1000 resumed from chunks on disk",
        "1500/2000 instances, 50.0 inst/s, ETA 10 s",          # 500 in 10 s, not 1500 in 10 s
        "1560/2000 instances, 12.4 inst/s, ETA 35 s",
    ]
    assert "\r" not in log.getvalue()


def test_log_has_a_line_per_tenth_and_ends_on_the_total(clock):
    log = io.StringIO()
    p = Progress(53, stream=log)
    for _ in range(53):
        clock.t += 0.1
        p.update(1)
    p.close()
    lines = log.getvalue().splitlines()
    assert lines[0] == "0/53 instances"
    assert [line.split(" ")[0] for line in lines[1:]] == [f"{6 * k}/53" for k in range(1, 9)] + ["53/53"]
    assert lines[-1] == "53/53 instances, 10.0 inst/s, ETA 0 s"
    assert "\r" not in log.getvalue()


def test_terminal_gets_a_tqdm_bar():
    term = Terminal()
    p = Progress(100, done=40, stream=term)
    p.update(60)
    p.close()
    assert "\r" in term.getvalue() and "100/100" in term.getvalue() and "inst/s" in term.getvalue()


@pytest.mark.parametrize("stream", [io.StringIO, Terminal])
def test_quiet_prints_nothing(stream):
    s = stream()
    p = Progress(10, done=2, quiet=True, stream=s)
    p.update(8)
    p.close()
    assert s.getvalue() == ""
