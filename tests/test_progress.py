"""The progress bar's ETA: the remaining work at the average rate so far."""

from __future__ import annotations

import io

from hypothesis import given
from hypothesis import strategies as st

from exort.research.progress import Progress, eta_text


def test_the_eta_is_the_remaining_share_at_the_average_rate() -> None:
    assert eta_text(30.0, 1.0, 4.0) == "1:30"
    assert eta_text(3600.0, 1.0, 2.0) == "1:00:00"
    assert eta_text(5.0, 0.0, 10.0) == "--:--"
    assert eta_text(5.0, 10.0, 10.0) == "0:00"


@given(elapsed=st.floats(0.0, 1e5), done=st.floats(1e-3, 1e3), extra=st.floats(0.0, 1e3))
def test_the_eta_never_goes_negative_and_parses_back(elapsed: float, done: float, extra: float) -> None:
    parts = [int(p) for p in eta_text(elapsed, done, done + extra).split(":")]
    seconds = sum(v * 60**i for i, v in enumerate(reversed(parts)))
    assert seconds >= 0 and abs(seconds - elapsed * extra / done) <= 0.5 + 1e-9 * seconds


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_shows_the_eta_on_a_terminal() -> None:
    stream = _Tty()
    bar = Progress(10, "work", stream=stream)
    bar.update(5)
    assert "ETA " in stream.getvalue()
