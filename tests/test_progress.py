"""The long jobs' progress line: what it says and how often it is shown, on a fake clock."""

import io

from tribots.core.progress import ProgressLine, clock, progress_text


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_the_text_has_the_total_and_the_time_left():
    assert progress_text(250, 1000, 30.0, "episodes") == (
        "250/1,000 episodes (25%), 0:30 elapsed, about 1:30 left"
    )
    assert progress_text(0, 10, 0.0, "runs").endswith("about ? left")  # no rate yet
    assert progress_text(10, 10, 3725.0, "runs").endswith("1:02:05 elapsed, about 0:00 left")


def test_clock():
    assert clock(0.4) == "0:00" and clock(59.6) == "1:00" and clock(3600) == "1:00:00"
    assert clock(float("nan")) == "?"


def test_off_a_terminal_a_line_now_and_then_and_the_last_at_the_end():
    out, t = io.StringIO(), FakeClock()
    p = ProgressLine(out, clock=t, every_s=10.0, tty=False)
    for i in range(30):  # one update a second for 30 s
        t.t = float(i)
        p(f"step {i}")
    assert out.getvalue().splitlines() == ["step 0", "step 10", "step 20"]
    p.end()
    assert out.getvalue().splitlines()[-1] == "step 29"
    p.end()  # nothing held back any more
    assert out.getvalue().splitlines()[-1] == "step 29"
    assert len(out.getvalue().splitlines()) == 4


def test_on_a_terminal_one_line_rewritten():
    out, t = io.StringIO(), FakeClock()
    p = ProgressLine(out, clock=t, tty=True)
    p("a")
    p("b")
    p.end()
    assert out.getvalue() == "\ra\033[K\rb\033[K\n"


def test_nothing_shown_nothing_ended():
    out = io.StringIO()
    ProgressLine(out, tty=True).end()
    ProgressLine(out, tty=False).end()
    assert out.getvalue() == ""
