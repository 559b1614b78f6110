"""A bad value is echoed by its two ends: a 100 kB path, key or value gives a short line."""

from __future__ import annotations

import argparse

import pytest

from robosim.argtypes import positive_float, positive_int
from robosim.guard import MAX_LINE, shorten
from tests._cli import one_line_error, robosim

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@given(text=st.text(alphabet="ab /", max_size=3000))
@settings(max_examples=60, deadline=None)
def test_shorten_bounds_the_line_and_keeps_short_text(text):
    out = shorten(text)
    assert len(out) <= MAX_LINE + 40
    if len(text) <= 160:
        assert out == text
    if text:
        assert out[0] == text[0] and out[-1] == text[-1]


@pytest.mark.parametrize("parse", [positive_float, positive_int])
def test_option_values_cut(parse):
    with pytest.raises(argparse.ArgumentTypeError) as exc:
        parse("x" * 100_000)
    assert len(str(exc.value)) < 200 and "[99,945 characters]" in str(exc.value)


def test_a_100_kb_path_gives_a_short_line(tmp_path):
    r = robosim("run", str(tmp_path / ("a" * 100_000)) + ".yaml")
    one_line_error(r, "characters]")
    assert len(r.stderr) < 400


def test_closed_stdout_refused_at_once():
    """Started with descriptor 1 closed: one line and status 2 before anything runs (the next
    file opened would otherwise get descriptor 1)."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "robosim", "limits"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True, timeout=120,
                       preexec_fn=lambda: __import__("os").close(1))
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip() == ("robosim: error: the output (stdout) is closed; give robosim "
                                "one, e.g. > /dev/null")
