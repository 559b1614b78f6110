"""BARN read from its publisher's own layout (world files + path files): the npz's worlds."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from robosim.benchmarks.barn import BarnSet, containment_centers_barn, load_barn
from robosim.benchmarks.barn_original import enclosed_cells, load_barn_folder, read_barn
from robosim.errors import BarnError
from tests._cli import robosim

BARN_DIR = Path(__file__).resolve().parents[3] / "shared" / "datasets" / "barn"
BARN_NPZ = BARN_DIR / "barn_dev_250.npz"
ORIGINAL = BARN_DIR / "original"
needs_original = pytest.mark.skipif(
    not (BARN_NPZ.is_file() and ORIGINAL.is_dir()),
    reason="needs ../shared/datasets/barn with original/ (absent in a fresh clone)",
)
#: The sample worlds in original/; 150 is not in the npz (it leaves out every multiple of 6).
SAMPLE_IDS = [1, 2, 3, 4, 5, 150, 299]
IN_NPZ = [1, 2, 3, 4, 5, 299]
#: Enclosed free cells the npz marks as obstacles, per sample world (from the npz itself).
ENCLOSED = {1: 1, 2: 0, 3: 0, 4: 0, 5: 0, 299: 8}


@pytest.fixture(scope="module")
def npz() -> BarnSet:
    if not BARN_NPZ.is_file():
        pytest.skip("needs ../shared/datasets/barn (absent in a fresh clone)")
    return load_barn(BARN_NPZ)


@pytest.fixture(scope="module")
def folder() -> BarnSet:
    if not ORIGINAL.is_dir():
        pytest.skip("needs ../shared/datasets/barn/original (absent in a fresh clone)")
    return load_barn_folder(ORIGINAL)


def subset(barn: BarnSet, world_ids: list[int]) -> BarnSet:
    """The worlds ``world_ids`` of ``barn``, in that order, as a BarnSet of their own."""
    idx = [barn.index_of(n) for n in world_ids]
    cells = [barn.path(i) for i in idx]
    return BarnSet(
        grids=barn.grids[idx],
        world_ids=barn.world_ids[idx],
        paths=np.concatenate(cells),
        path_offsets=np.concatenate([[0], np.cumsum([len(p) for p in cells])]).astype(np.int64),
    )


def assert_same_set(a: BarnSet, b: BarnSet) -> None:
    for name in ("grids", "world_ids", "paths", "path_offsets"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), name


# ------------------------------------------------------------------------------------------
# The samples against the npz


@needs_original
def test_folder_equals_npz_for_every_sample_world(folder: BarnSet, npz: BarnSet) -> None:
    assert folder.world_ids.tolist() == SAMPLE_IDS  # by number, not by file name (150 < 2)
    assert [n for n in SAMPLE_IDS if n in npz.world_ids] == IN_NPZ
    assert_same_set(subset(folder, IN_NPZ), subset(npz, IN_NPZ))
    # The loaders' own arrays: same dtypes, contiguous and read-only, as load_barn gives.
    for name in ("grids", "world_ids", "paths", "path_offsets"):
        a = getattr(folder, name)
        assert a.dtype == getattr(npz, name).dtype
        assert a.flags.c_contiguous and not a.flags.writeable


@needs_original
@pytest.mark.parametrize("world_id", IN_NPZ)
def test_each_sample_world(folder: BarnSet, npz: BarnSet, world_id: int) -> None:
    i, k = folder.index_of(world_id), npz.index_of(world_id)
    assert np.array_equal(folder.grid(i), npz.grid(k))
    assert np.array_equal(folder.path(i), npz.path(k))
    assert folder.reference_path_length_m(i) == npz.reference_path_length_m(k)


@needs_original
def test_world_150_is_held_out_of_the_npz(folder: BarnSet, npz: BarnSet) -> None:
    # The npz holds the 250 worlds whose numbers are not multiples of 6.
    assert sorted(set(range(300)) - set(npz.world_ids.tolist())) == list(range(0, 300, 6))
    i = folder.index_of(150)
    grid, path = folder.grid(i), folder.path(i)
    assert grid[0].all() and grid[29].all()  # the side walls, as in every npz world
    assert not grid[path[:, 0], path[:, 1]].any()
    assert path[0, 1] == 0 and path[-1, 1] == 29


@needs_original
def test_load_barn_takes_the_folder(folder: BarnSet) -> None:
    assert_same_set(read_barn(ORIGINAL), folder)


def sample_posts(world_id: int) -> np.ndarray:
    """(x, y) m of every unit_cylinder pose of a sample world file, parsed here on its own."""
    world = ET.parse(ORIGINAL / "world_files" / f"world_{world_id}.world").getroot().find("world")
    return np.array([
        [float(v) for v in m.find("pose").text.split()[:2]]
        for m in world.findall("model") if m.get("name").startswith("unit_cylinder")
    ])


@needs_original
@pytest.mark.parametrize("world_id", SAMPLE_IDS)
def test_pose_to_cell(npz: BarnSet, world_id: int) -> None:
    xy = sample_posts(world_id)
    rc = (xy - [-4.425, 5.175]) / 0.15
    assert np.abs(rc - np.rint(rc)).max() < 1e-12  # every post on the 0.15 m lattice
    rows, cols = np.rint(rc).astype(int).T
    field = cols >= 0
    # Behind the field: exactly the containment U robosim adds itself.
    key = {(round(x, 6), round(y, 6)) for x, y in xy[~field]}
    assert key == {(round(x, 6), round(y, 6)) for x, y in containment_centers_barn()}
    posts = np.zeros((30, 30), dtype=bool)
    posts[rows[field], cols[field]] = True
    assert np.array_equal(load_barn_folder(ORIGINAL, fill_enclosed=False).grid(
        SAMPLE_IDS.index(world_id)), posts)
    if world_id in npz.world_ids:
        grid = npz.grid(npz.index_of(world_id))
        # Every post is an obstacle cell of the npz; its other obstacle cells are the pockets
        # that no 8-connected chain of free cells joins to column 0 or 29.
        assert not (posts & ~grid).any()
        assert np.array_equal(grid & ~posts, enclosed_cells(posts))
        assert int((grid & ~posts).sum()) == ENCLOSED[world_id]


# ------------------------------------------------------------------------------------------
# The bench on the folder and on the npz



def strip_times(rows: list[dict]) -> list[dict]:
    """Rows without their wall-clock runtimes and without the source's path (``npz``), which
    names the folder or the file the worlds came from and so differs by design."""
    return [{k: v for k, v in r.items() if k not in ("runtime_ms", "mean_runtime_ms", "npz")}
            for r in rows]


@pytest.mark.slow
@needs_original
def test_bench_on_the_folder_equals_the_npz(tmp_path: Path) -> None:
    # Worlds 1 and 2: the npz's first two, so each world's "index" (its place in the file) is
    # the same in both; world 1 has an enclosed cell, so its density needs the pockets closed.
    ids = (1, 2)
    for sub, stem, suffix in (("world_files", "world", ".world"), ("path_files", "path", ".npy")):
        (tmp_path / sub).mkdir()
        for n in ids:
            shutil.copy(ORIGINAL / sub / f"{stem}_{n}{suffix}", tmp_path / sub)
    a = robosim("bench", "barn", str(tmp_path), "--json")
    b = robosim("bench", "barn", str(BARN_NPZ), "--worlds", "1,2", "--json")
    assert a.returncode == 0, a.stderr
    assert b.returncode == 0, b.stderr
    ra, rb = json.loads(a.stdout), json.loads(b.stdout)
    assert ra[-1]["npz"] == str(tmp_path) and rb[-1]["npz"] == str(BARN_NPZ)
    assert [r["world_id"] for r in ra[:-1]] == list(ids)
    assert strip_times(ra) == strip_times(rb)


# ------------------------------------------------------------------------------------------
# Bad input, in small files of our own

X0, Y0, CELL = -4.425, 5.175, 0.15


def cell_xy(r: int, c: int) -> tuple[float, float]:
    return (X0 + CELL * r, Y0 + CELL * c)


def walls() -> list[tuple[float, float]]:
    """The containment U and the side walls (rows 0 and 29): a world with an empty field."""
    pts = [tuple(p) for p in containment_centers_barn().tolist()]
    return pts + [cell_xy(r, c) for r in (0, 29) for c in range(30)]


def post(k: int, x: float, y: float, *, radius: str = "0.075000", pose: str | None = None,
         name: str | None = None) -> str:
    pose = f"{x:.6f} {y:.6f} 0.000000 0.000000 0.000000 0.000000" if pose is None else pose
    return (
        f"<model name='{name or f'unit_cylinder_{k}'}'><static>1</static>"
        f"<pose frame=''>{pose}</pose><link name='link'><collision name='collision'>"
        f"<geometry><cylinder><radius>{radius}</radius><length>1</length></cylinder>"
        "</geometry></collision></link></model>\n"
    )


def sdf(posts: list[tuple[float, float]], *, extra: str = "", state: str = "") -> str:
    """A BARN-like SDF world: a ground plane and one unit_cylinder model per post."""
    models = "".join(post(k, x, y) for k, (x, y) in enumerate(posts))
    return (
        "<sdf version='1.6'><world name='default'>"
        "<model name='ground_plane'><static>1</static></model>\n"
        f"{models}{extra}<state world_name='default'>{state}</state></world></sdf>\n"
    )


def path_cells() -> np.ndarray:
    return np.array([[5, c] for c in range(30)], dtype=np.int64)


def make_folder(root: Path, worlds: dict[int, str], paths: dict[int, np.ndarray]) -> Path:
    (root / "world_files").mkdir(parents=True)
    (root / "path_files").mkdir()
    for n, text in worlds.items():
        (root / "world_files" / f"world_{n}.world").write_text(text)
    for n, cells in paths.items():
        np.save(root / "path_files" / f"path_{n}.npy", cells)
    return root


def test_small_folder(tmp_path: Path) -> None:
    # A ring of posts around cell (10, 10) encloses it; cell (20, 20) touches free space only
    # diagonally, through the corner between posts (19, 20) and (20, 19): 8-connected, so free.
    ring = [cell_xy(10 + dr, 10 + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    corner = [cell_xy(r, c) for r, c in ((19, 20), (20, 19), (21, 20), (20, 21), (21, 21),
                                         (21, 19), (19, 21))]
    folder = make_folder(tmp_path, {7: sdf(walls() + ring + corner), 3: sdf(walls())},
                         {7: path_cells(), 3: path_cells()[::-1].copy()})
    barn = load_barn_folder(folder)
    assert barn.world_ids.tolist() == [3, 7]
    g = barn.grid(1)
    assert g[10, 10] and not g[20, 20]
    assert int(g.sum()) == 60 + 8 + 1 + 7
    assert not load_barn_folder(folder, fill_enclosed=False).grid(1)[10, 10]
    assert np.array_equal(barn.path(0), path_cells()[::-1])
    assert_same_set(read_barn(folder), barn)


def test_repository_layout(tmp_path: Path) -> None:
    # BARN's repository keeps the world files beside path_files/, not in world_files/.
    (tmp_path / "path_files").mkdir()
    (tmp_path / "world_4.world").write_text(sdf(walls()))
    np.save(tmp_path / "path_files" / "path_4.npy", path_cells())
    assert load_barn_folder(tmp_path).world_ids.tolist() == [4]


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(BarnError, match=r"nope: no such folder"):
        load_barn_folder(tmp_path / "nope")
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(BarnError, match=r"file: not a folder"):
        load_barn_folder(f)


def test_no_world_files(tmp_path: Path) -> None:
    folder = make_folder(tmp_path, {}, {1: path_cells()})
    with pytest.raises(BarnError, match=r"no world_N\.world files") as err:
        load_barn_folder(folder)
    assert str(err.value).startswith(str(folder))


def test_no_path_folder(tmp_path: Path) -> None:
    (tmp_path / "world_files").mkdir()
    (tmp_path / "world_files" / "world_1.world").write_text(sdf(walls()))
    with pytest.raises(BarnError, match=r"path_files: no such folder"):
        load_barn_folder(tmp_path)


@pytest.mark.parametrize(
    ("worlds", "paths", "culprit", "pattern"),
    [
        ([1, 2], [1], "world_files/world_2.world", r"no matching path file .*path_2\.npy"),
        ([1], [1, 3], "path_files/path_3.npy", r"no matching world file .*world_3\.world"),
    ],
)
def test_mismatched_numbers(tmp_path: Path, worlds: list[int], paths: list[int], culprit: str,
                            pattern: str) -> None:
    folder = make_folder(tmp_path, {n: sdf(walls()) for n in worlds},
                         {n: path_cells() for n in paths})
    with pytest.raises(BarnError, match=pattern) as err:
        load_barn_folder(folder)
    assert str(err.value).startswith(str(folder / culprit))


def test_badly_numbered_file(tmp_path: Path) -> None:
    folder = make_folder(tmp_path, {1: sdf(walls())}, {1: path_cells()})
    (folder / "world_files" / "world_01.world").write_text(sdf(walls()))
    with pytest.raises(BarnError, match=r"world_01\.world: not named world_N\.world"):
        load_barn_folder(folder)


def _moved(k: int, dx: float, dy: float) -> list[tuple[float, float]]:
    pts = walls()
    x, y = pts[k]
    pts[k] = (x + dx, y + dy)
    return pts


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("<sdf><world>", r"not well-formed XML"),
        ("<world></world>", r"not an SDF world \(root element <world>"),
        ("<sdf version='1.6'></sdf>", r"expected one <world> in <sdf>, found 0"),
        # Off the lattice by 1 cm, and on it but outside the grid (row 30).
        (sdf(_moved(130, 0.01, 0.0)), r"'unit_cylinder_130' at .* does not fall on a cell: "
                                      r"10\.000 mm from the nearest cell centre \(row 29"),
        (sdf(walls() + [cell_xy(30, 5)]), r"does not fall on a cell: lattice point \(row 30, "
                                          r"col 5\) is outside the 30 x 30 grid"),
        (sdf(walls()[1:]), r"the containment U lacks 1 of its 96 posts"),
        (sdf(walls(), extra=post(999, 0.0, 0.0, pose="1 2 3")),
         r"'unit_cylinder_999': <pose> '1 2 3' is not 6 finite numbers"),
        (sdf(walls(), extra=post(999, *cell_xy(5, 5), radius="0.2")),
         r"'unit_cylinder_999': cylinder radius '0.2', expected 0.075 m"),
        (sdf(walls(), extra=post(999, *cell_xy(5, 5), pose="-3.675 5.925 0 0.3 0 0")),
         r"'unit_cylinder_999': tilted"),
        (sdf(walls(), extra=post(0, *cell_xy(5, 5), name="unit_box_0")),
         r"model 'unit_box_0' is not a BARN post"),
        (sdf(walls(), state="<model name='unit_cylinder_3'><pose>0 0 0 0 0 0</pose></model>"),
         r"'unit_cylinder_3': <pose> puts it at .* but <state> at \(0\.000000, 0\.000000\)"),
    ],
)
def test_bad_world_file(tmp_path: Path, text: str, pattern: str) -> None:
    folder = make_folder(tmp_path, {1: sdf(walls()), 2: text}, {1: path_cells(), 2: path_cells()})
    with pytest.raises(BarnError, match=pattern) as err:
        load_barn_folder(folder)
    assert str(err.value).startswith(str(folder / "world_files" / "world_2.world"))


@pytest.mark.parametrize(
    ("cells", "pattern"),
    [
        (np.zeros((5, 3), np.int64), r"must be a \(k, 2\) integer array .* got shape \(5, 3\)"),
        (np.zeros(10, np.int64), r"must be a \(k, 2\) integer array .* got shape \(10,\)"),
        (np.zeros((5, 2), np.float64), r"must be a \(k, 2\) integer array .* float64"),
        (np.zeros((0, 2), np.int64), r"with k >= 1, got shape \(0, 2\)"),
        (np.full((5, 2), 30, np.int64), r"cells outside the 30 x 30 grid"),
        (np.array([[1, 2], "ab"], dtype=object), r"not a readable \.npy array"),
        (b"junk", r"not a readable \.npy array"),
        ({"a": np.zeros((3, 2), np.int64)}, r"expected a \.npy array, got an \.npz archive"),
    ],
)
def test_bad_path_file(tmp_path: Path, cells: object, pattern: str) -> None:
    folder = make_folder(tmp_path, {1: sdf(walls())}, {})
    target = folder / "path_files" / "path_1.npy"
    if isinstance(cells, bytes):
        target.write_bytes(cells)
    elif isinstance(cells, dict):
        with target.open("wb") as f:
            np.savez(f, **cells)
    else:
        np.save(target, cells, allow_pickle=True)
    with pytest.raises(BarnError, match=pattern) as err:
        load_barn_folder(folder)
    assert str(err.value).startswith(str(target))
