"""Saved grids (``run --save-grid``, ``map --save-grid``) read back by their one loader,
``robosim.evidence.grid_file.load_grid``, and ``robosim grid``: a good grid round-trips, and
each damage is one line naming the file and the key, exit 2, nothing written."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from robosim.errors import UsageError
from robosim.evidence.grid_file import GRID_KEYS, load_grid
from tests._cli import SMALL, one_line_error, robosim, world


def good_arrays(ny: int = 3, nx: int = 4) -> dict[str, np.ndarray]:
    """The arrays of a valid saved grid of ``ny`` x ``nx`` cells."""
    rng = np.random.default_rng(0)
    m = rng.random((ny, nx, 3))
    m /= m.sum(axis=-1, keepdims=True)
    return {"masses": m, "decisions": np.zeros((ny, nx), np.int8),
            "truth": np.ones((ny, nx), np.int8), "x_min_m": np.array(-1.0),
            "y_min_m": np.array(2.0), "cell_size_m": np.array(0.25), "rule": np.array("dsmh"),
            "world": np.array("w"), "codes": np.array("codes")}


def save(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    np.savez_compressed(path, **arrays)
    return path


def test_a_run_grid_round_trips_and_is_drawn(tmp_path):
    w = world(tmp_path, SMALL + "goal: {x: 3, y: 3}\nlimits: {max_time: 2}\n"
                                "grid: {cell_size: 0.2}\n")
    npz, png = tmp_path / "g.npz", tmp_path / "g.png"
    assert robosim("run", str(w), "--save-grid", str(npz), cwd=tmp_path).returncode == 0
    g = load_grid(npz)
    with np.load(npz) as z:
        assert np.array_equal(g.masses, z["masses"]) and g.shape == z["decisions"].shape
        assert np.array_equal(g.truth, z["truth"]) and g.rule == str(z["rule"]) == "dsmh"
        assert g.cell_size_m == 0.2 and g.world == "small"
    p = robosim("grid", str(npz), "--png", str(png), "--json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    ny, nx = g.shape
    assert (doc["nx"], doc["ny"]) == (nx, ny) == (20, 20)
    assert sum(doc["decisions"].values()) == nx * ny
    assert doc["decisions"]["empty"] == int((g.decisions == 0).sum())
    import imageio.v3 as iio

    img = iio.imread(png)
    assert img.shape == (1600, 1600, 3)  # 20 cells enlarged 80 times
    text = robosim("grid", str(npz), cwd=tmp_path)
    assert text.returncode == 0 and "20 x 20 of 0.2 m" in text.stdout


def test_a_log_grid_loads(tmp_path):
    from tests.logs.conftest import corridor_rows, sonar8_folder

    folder = sonar8_folder(tmp_path / "u8", corridor_rows(8))
    npz = tmp_path / "m.npz"
    p = robosim("map", str(folder), "--cell-size", "0.2", "--save-grid", str(npz), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    g = load_grid(npz)
    assert g.masses.shape[:2] == g.shape and (g.truth == 2).all()


def _damaged(arrays: dict[str, np.ndarray], key: str, value) -> dict[str, np.ndarray]:
    out = dict(arrays)
    if value is None:
        del out[key]
    else:
        out[key] = value(out[key]) if callable(value) else value
    return out


def _masses_sum(m):
    m = m.copy()
    m[0, 0] = (0.5, 0.5, 0.5)
    return m


DAMAGES = [
    *[(k.name, None, "missing") for k in GRID_KEYS],
    ("masses", lambda m: m.astype(np.float32), "expected float64 masses"),
    ("masses", lambda m: m[..., :2], "expected float64 masses of shape (ny, nx, 3)"),
    ("masses", lambda m: m[..., 0], "expected float64 masses"),
    ("masses", lambda m: np.where(m > 0.5, np.nan, m), "holds NaN"),
    ("masses", lambda m: -m, "expected masses in [0, 1]"),
    ("masses", lambda m: m * 2, "expected masses in [0, 1]"),
    ("masses", _masses_sum, "sum 0.5 away from 1"),
    ("masses", lambda m: m.astype(object), "Python objects"),
    ("masses", lambda m: m.astype(">f8"), "expected float64 masses"),
    ("decisions", lambda d: d + 5, "expected the codes 0 empty"),
    ("decisions", lambda d: d[:2], "2 x 4 cells, but masses has 3 x 4"),
    ("truth", lambda t: t.astype(np.int64), "expected int8 truth codes"),
    ("truth", lambda t: t - 3, "expected the codes 0 free"),
    ("x_min_m", np.array(np.inf), "expected a finite coordinate"),
    ("y_min_m", np.array(1e300), "expected a finite coordinate"),
    ("x_min_m", np.array([0.0, 1.0]), "expected a float64 value"),
    ("x_min_m", np.array(3), "expected a float64 value"),
    ("cell_size_m", np.array(0.0), "expected a cell of 1e-06"),
    ("cell_size_m", np.array(5e-324), "expected a cell of 1e-06"),
    ("cell_size_m", np.array(np.nan), "expected a cell of 1e-06"),
    ("cell_size_m", np.array(5e6), "beyond the coordinate limit"),
    ("rule", np.array("dsmt"), "is not a fusion rule robosim knows"),
    ("rule", np.array("x" * 100_000), "is not a fusion rule robosim knows"),
    ("rule", np.array(3.0), "expected text"),
    ("world", np.array(["a", "b"]), "expected text"),
    ("codes", np.array(b"bytes"), "expected text"),
]


@pytest.mark.parametrize("key, value, needle", DAMAGES,
                         ids=[f"{k}-{i}" for i, (k, _, _) in enumerate(DAMAGES)])
def test_each_damage_is_one_line_naming_file_and_key(tmp_path, key, value, needle):
    bad = save(tmp_path / "bad.npz", _damaged(good_arrays(), key, value))
    png = tmp_path / "out.png"
    before = bad.read_bytes()
    p = robosim("grid", str(bad), "--png", str(png), cwd=tmp_path)
    one_line_error(p, str(bad), f"not a robosim grid: {key}", needle)
    assert not png.exists() and bad.read_bytes() == before
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.npz"]


def test_the_good_grid_of_the_damage_table_loads(tmp_path):
    g = load_grid(save(tmp_path / "g.npz", good_arrays()))
    assert g.shape == (3, 4) and g.x_min_m == -1.0 and g.rule == "dsmh"


def test_damaged_files_are_named(tmp_path):
    good = save(tmp_path / "g.npz", good_arrays())
    raw = good.read_bytes()
    cases = {
        "text.npz": (b"not a zip at all", "not a zip archive"),
        "cut.npz": (raw[: len(raw) // 2], "not a zip archive"),
    }
    for name, (data, needle) in cases.items():
        (tmp_path / name).write_bytes(data)
        one_line_error(robosim("grid", name, cwd=tmp_path), name, needle)
    one_line_error(robosim("grid", "absent.npz", cwd=tmp_path), "absent.npz", "not found")
    one_line_error(robosim("grid", ".", cwd=tmp_path), "is a folder")


def test_a_header_declaring_a_huge_shape_is_refused_before_loading(tmp_path):
    # A masses member whose header says 10^6 x 10^6 cells over a few bytes: numpy would
    # allocate the declared shape before reading.
    path = tmp_path / "huge.npz"
    arrays = good_arrays()
    with zipfile.ZipFile(path, "w") as z:
        for name, a in arrays.items():
            with z.open(f"{name}.npy", "w") as f:
                if name == "masses":
                    np.lib.format.write_array_header_1_0(
                        f, {"descr": "<f8", "fortran_order": False,
                            "shape": (10**6, 10**6, 3)})
                    f.write(b"\0" * 64)
                else:
                    np.lib.format.write_array(f, a)
    one_line_error(robosim("grid", str(path), cwd=tmp_path), str(path), "masses",
                   "a damaged or crafted file")


def test_cells_beyond_the_grid_limit_are_refused_from_the_header(tmp_path, monkeypatch):
    path = save(tmp_path / "g.npz", good_arrays(ny=4, nx=4))
    monkeypatch.setenv("ROBOSIM_MAX_GRID_CELLS", "15")
    with pytest.raises(UsageError, match="a grid of 16 cells.*ROBOSIM_MAX_GRID_CELLS"):
        load_grid(path)


def test_png_over_the_grid_itself_is_refused(tmp_path):
    path = save(tmp_path / "g.npz", good_arrays())
    named_png = tmp_path / "g.png"
    named_png.write_bytes(path.read_bytes())  # a grid file that happens to end in .png
    before = named_png.read_bytes()
    one_line_error(robosim("grid", str(named_png), "--png", str(named_png), cwd=tmp_path),
                   "--png", "robosim never writes over an input")
    assert named_png.read_bytes() == before
