"""Fuzzing (issue 18, item 8): random world documents and command lines. Every outcome is a
result or one line and exit status 2, never a traceback, a hang or a file left behind.

Bounded in CI: 50 examples per test (profile ``ci``, the default). The longer run:

    HYPOTHESIS_PROFILE=long python -m pytest tests/test_fuzz.py      # 2,000 examples each
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

settings.register_profile("ci", max_examples=50, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.register_profile("long", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# Numbers of every kind a file can hold: ordinary, huge, tiny, negative, and text that looks
# like a number.
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-20, max_value=20),
    st.integers(min_value=-10**20, max_value=10**20),
    st.sampled_from(["1e-1", "4", "", "nan", "1.0e+400"]),
    st.booleans(), st.none(),
)
point = st.lists(numbers, min_size=0, max_size=3)
anything = st.recursive(numbers | st.text(max_size=8),
                        lambda kids: st.lists(kids, max_size=4)
                        | st.dictionaries(st.text(max_size=6), kids, max_size=4),
                        max_leaves=12)


def maybe(strategy):
    return st.one_of(strategy, anything)


wall = st.one_of(
    st.fixed_dictionaries({"points": st.lists(point, max_size=4)},
                          optional={"thickness": numbers, "closed": st.booleans()}),
    st.fixed_dictionaries({"arc": st.fixed_dictionaries(
        {"center": point, "radius": numbers, "start": numbers, "end": numbers})}),
    st.fixed_dictionaries({"circle": st.fixed_dictionaries({"center": point,
                                                            "radius": numbers})}),
    anything,
)
world_doc = st.fixed_dictionaries(
    {"name": maybe(st.just("fuzz"))},
    optional={
        "arena": maybe(st.fixed_dictionaries({"width": numbers, "height": numbers},
                                             optional={"origin": point})),
        "start": maybe(st.fixed_dictionaries({"x": numbers, "y": numbers},
                                             optional={"heading": numbers})),
        "goal": maybe(st.fixed_dictionaries({"x": numbers, "y": numbers})),
        "walls": st.lists(wall, max_size=3),
        "grid": maybe(st.fixed_dictionaries({}, optional={"cell_size": numbers,
                                                          "rule": st.text(max_size=6)})),
        "limits": maybe(st.fixed_dictionaries({}, optional={"dt": numbers,
                                                            "max_time": numbers})),
        "map": maybe(st.fixed_dictionaries({"file": st.sampled_from(["x.npy", "..", "/dev/zero",
                                                                     "../../etc/passwd"])})),
        "sonar": anything, "controller": anything, "seed": numbers,
    },
)


def _dump(doc) -> str:
    def clean(v):  # YAML cannot write NaN keys etc.: keep it a document a user could write
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return yaml.safe_dump(clean(doc))


@given(doc=world_doc)
def test_world_documents(tmp_path_factory, doc):
    """Loading any document gives a World or one RobosimError, quickly."""
    from robosim.errors import RobosimError
    from robosim.world import load_world

    folder = tmp_path_factory.mktemp("w")
    path = folder / "w.yaml"
    path.write_text(_dump(doc))
    try:
        load_world(path)
    except RobosimError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 2000


@given(text=st.text(max_size=300))
def test_yaml_text(tmp_path_factory, text):
    from robosim.errors import RobosimError
    from robosim.world import load_world

    path = tmp_path_factory.mktemp("t") / "w.yaml"
    path.write_bytes(text.encode("utf-8", "replace"))
    try:
        load_world(path)
    except RobosimError as exc:
        assert "\n" not in str(exc)


SMALL = "name: s\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\nlimits: {max_time: 2}\n"
OPTIONS = ["--gif", "--mp4", "--png", "--every", "--fps", "--width", "--seed", "--cell-size",
           "--rule", "--controller", "--start", "--goal", "--json", "--robot", "--debug"]
VALUES = ["a.gif", "a.mp4", "a.png", "a.txt", ".", "/dev/null", "0", "1", "-1", "nan", "1e300",
          "120", "5", "0.5", "planner", "dsmh", "x", "", "2", "3", "1.0"]


@given(argv=st.lists(st.sampled_from(OPTIONS + VALUES), max_size=8))
def test_command_lines(tmp_path_factory, argv, capsys):
    """``robosim run W <random options>``: exit 0 or 2 and one message, nothing left behind."""
    from robosim import cli

    folder = tmp_path_factory.mktemp("c")
    (folder / "w.yaml").write_text(SMALL)
    here = Path.cwd()
    os.chdir(folder)
    try:
        try:
            status = cli.main(["run", "w.yaml", *[a for a in argv if a != "--debug"]])
        except SystemExit as exc:  # argparse
            status = exc.code
    finally:
        os.chdir(here)
    err = capsys.readouterr().err
    assert status in (0, 2), (argv, err)
    assert "Traceback" not in err
    assert not [p for p in folder.iterdir() if ".tmp-" in p.name]
