"""A trace file is checked against its schema on load (robosim.sim.trace_schema): keys, kinds,
shapes with their named axes agreeing, ranges, the readings bounded; every other file gets one
message naming the file and the key."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosim.errors import UsageError
from robosim.sim.trace import Trace
from robosim.sim.trace_schema import TRACE_KEYS

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

FAST = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def arrays(n: int = 3, s: int = 16) -> dict[str, np.ndarray]:
    """The arrays of a valid trace of ``n`` readings of ``s`` sonars."""
    return {
        "format": np.array(1), "robot_poses": np.zeros((n, 3)),
        "sonar_poses": np.zeros((n, s, 3)), "ranges_m": np.full((n, s), np.inf),
        "commands": np.full((n, 2), np.nan),
        "world_json": np.array(json.dumps({"name": "x"})), "base_dir": np.array(""),
        "walls_digest": np.array("ab"), "outcome": np.array("goal"),
        "success": np.array(True), "sim_time_s": np.array(1.5),
        "path_length_m": np.array(0.25), "steps": np.array(15),
    }


def _save(tmp_path, a) -> str:
    p = tmp_path / "t.npz"
    np.savez(p, **a)
    return str(p)


@given(n=st.integers(0, 20), s=st.integers(1, 20))
@FAST
def test_valid_traces_load(tmp_path_factory, n, s):
    a = arrays(n, s)
    t = Trace.load(_save(tmp_path_factory.mktemp("t"), a))
    assert len(t) == n and t.sonar_poses.shape == (n, s, 3) and t.steps == 15


# Values of every kind a crafted file may hold for any key.
wrong = st.one_of(
    st.just(np.array("text")), st.just(np.array(["a", "b"])), st.just(np.zeros((2, 16, 2))),
    st.just(np.zeros(())), st.just(np.zeros((3,))), st.just(np.zeros((4, 16))),
    st.just(np.array([1, 2, 3])), st.just(np.array(True)), st.just(np.zeros((3, 3), bool)),
)


@given(key=st.sampled_from([k.name for k in TRACE_KEYS]), value=wrong)
@FAST
def test_a_wrong_key_is_named(tmp_path_factory, key, value):
    """Whatever one key holds, the trace loads only if that value fits its row; otherwise one
    message names the file and that key."""
    a = arrays()
    a[key] = value
    path = _save(tmp_path_factory.mktemp("t"), a)
    try:
        Trace.load(path)
    except UsageError as exc:
        assert str(exc).startswith(f"{path}: not a robosim trace: {key}: "), str(exc)
    else:
        row = next(k for k in TRACE_KEYS if k.name == key)
        fits = np.asarray(value).ndim == len(row.shape)
        assert fits and np.asarray(value).dtype.kind in {"float": "f", "int": "iu",
                                                          "bool": "b", "str": "U"}[row.kind]


@pytest.mark.parametrize("key, value, needle", [
    ("format", np.array([1, 1]), "format: expected a single value of whole numbers, got int64 "
                                 "of shape (2,)"),
    ("sim_time_s", np.zeros(3), "sim_time_s: expected a single value"),
    ("sonar_poses", np.zeros((3, 16, 2)), "sonar_poses: expected 3 along axis 2"),
    ("ranges_m", np.array(["a"] * 16 * 3).reshape(3, 16), "ranges_m: expected an array"),
    ("ranges_m", np.array(1.0), "ranges_m: expected an array (n, s)"),
    ("ranges_m", np.zeros((2, 16)), "ranges_m: 2 along axis 0, but robot_poses has 3"),
    ("ranges_m", np.full((3, 16), np.nan), "ranges_m: holds NaN"),
    ("ranges_m", np.full((3, 16), -1.0), "ranges_m: holds a value below 0"),
    ("robot_poses", np.full((3, 3), np.inf), "robot_poses: holds an infinity"),
    ("steps", np.array(-4), "steps: holds a value below 0: -4"),
])
def test_messages(tmp_path, key, value, needle):
    a = arrays()
    a[key] = value
    with pytest.raises(UsageError, match="not a robosim trace") as exc:
        Trace.load(_save(tmp_path, a))
    assert needle in str(exc.value)


def test_missing_key(tmp_path):
    a = arrays()
    del a["commands"]
    with pytest.raises(UsageError, match=r"commands: missing \(expected an array \(n, 2\)"):
        Trace.load(_save(tmp_path, a))


def test_readings_bounded(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOSIM_MAX_TRACE_READINGS", "10")
    path = _save(tmp_path, arrays(n=11))
    with pytest.raises(UsageError, match=r"a trace of 11 readings; the limit is 10.*"
                                         r"ROBOSIM_MAX_TRACE_READINGS"):
        Trace.load(path)
    monkeypatch.setenv("ROBOSIM_MAX_TRACE_READINGS", "11")
    assert len(Trace.load(path)) == 11


def test_header_declaring_a_huge_shape(tmp_path):
    """A member whose .npy header declares 10**12 elements over 32 bytes is refused from the
    header: numpy would allocate the declared shape first."""
    import io
    import zipfile

    hdr = np.lib.format.header_data_from_array_1_0(np.zeros(4))
    hdr["shape"] = (10**12,)
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, hdr)
    buf.write(np.zeros(4).tobytes())
    p = tmp_path / "t.npz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("ranges_m.npy", buf.getvalue())
    with pytest.raises(UsageError, match=r"array 'ranges_m' declares a shape of 1000000000000 "
                                         r"<f8 \(7.28 TiB\) but holds 32 bytes"):
        Trace.load(p)


def test_readings_over_the_limit_refused_from_the_header(tmp_path, monkeypatch):
    """A trace of more readings than ROBOSIM_MAX_TRACE_READINGS is refused from its
    robot_poses header, before numpy reads any array."""
    path = _save(tmp_path, arrays(n=5))
    monkeypatch.setenv("ROBOSIM_MAX_TRACE_READINGS", "4")

    def no_load(*args, **kwargs):
        raise AssertionError("an array was read")

    monkeypatch.setattr(np, "load", no_load)
    with pytest.raises(UsageError, match=r"a trace of 5 readings.*ROBOSIM_MAX_TRACE_READINGS"):
        Trace.load(path)
