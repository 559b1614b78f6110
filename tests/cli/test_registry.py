"""Registries: lazy entry points, duplicates refused, and a rule, a controller and a map format
registered from outside the package used everywhere (grid updates, world files, runs)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numba
import numpy as np
import pytest

from robosim import control, evidence, sim
from robosim.errors import RegistryError
from robosim.evidence import rules
from robosim.evidence.grid import EvidenceGrid
from robosim.registry import Registry
from robosim.world import WorldError, maps, world_from_dict


def test_entry_points_resolve_on_first_use_only() -> None:
    code = ("import sys; from robosim.control import CONTROLLERS; "
            "a = 'robosim.control.planner' in sys.modules; CONTROLLERS.get('planner'); "
            "print(a, 'robosim.control.planner' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "True"]


def test_duplicates_and_shadowing_aliases_are_refused() -> None:
    reg: Registry[object] = Registry("thing")
    reg.register("a", "math:sqrt", aliases=("alpha",))
    with pytest.raises(RegistryError, match="thing 'a' is already registered"):
        reg.register("a", len)
    with pytest.raises(RegistryError, match="thing 'alpha' is already registered"):
        reg.register("alpha", len)
    with pytest.raises(RegistryError, match="thing 'b' is already registered"):
        reg.register("b", len, aliases=("b",))
    assert reg.get("alpha") is math.sqrt and reg.names() == ["a"]
    with pytest.raises(RegistryError, match=r"unknown thing 'aa'; did you mean 'a'\?"):
        reg.get("aa")
    with pytest.raises(RegistryError, match="expected 'package.module:attr'"):
        reg.register("c", "math.sqrt")
    reg.register("d", "math:no_such_name")
    with pytest.raises(RegistryError, match="math has no 'no_such_name'"):
        reg.get("d")


def test_builtin_names_cannot_be_replaced() -> None:
    with pytest.raises(RegistryError, match="already registered"):
        evidence.register_rule("dsmh", rules.pcr5)
    with pytest.raises(RegistryError, match="already registered"):
        control.register("planner", "robosim.control.reactive:Reactive")


# --- a rule from outside ------------------------------------------------------------------------


def averaging(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A toy rule: the mean of the two mass triples (not a fusion rule anyone should use)."""
    return 0.5 * (np.asarray(a) + np.asarray(b))


@pytest.fixture
def outside_rules() -> Iterator[None]:
    evidence.register_rule("test_dsmh_numpy", rules.dsmh)  # the reference, without its twin
    evidence.register_rule("test_mean", f"{__name__}:averaging")
    yield
    evidence.RULES.unregister("test_dsmh_numpy")
    evidence.RULES.unregister("test_mean")


def ring_readings(seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(25):
        x, y, th = rng.uniform(1.0, 7.0), rng.uniform(1.0, 5.0), rng.uniform(-math.pi, math.pi)
        poses = np.column_stack([np.full(16, x), np.full(16, y),
                                 th + np.linspace(-math.pi, math.pi, 16, endpoint=False)])
        ranges = rng.uniform(0.3, 6.0, 16)
        ranges[ranges > 5.0] = math.inf  # some without echo
        out.append((poses, ranges))
    return out


@pytest.mark.usefixtures("outside_rules")
def test_a_registered_rule_updates_a_grid_like_its_compiled_twin() -> None:
    # The grid's path for a rule with no compiled twin (beam by beam, the numpy function) gives
    # the compiled DSmH's masses and decisions when handed DSmH's numpy function.
    compiled = EvidenceGrid(width_m=8.0, height_m=6.0, cell_size_m=0.2, rule="dsmh")
    numpy_path = EvidenceGrid(width_m=8.0, height_m=6.0, cell_size_m=0.2, rule="test_dsmh_numpy")
    for poses, ranges in ring_readings(4):
        assert compiled.update(poses, ranges) == numpy_path.update(poses, ranges)
    np.testing.assert_allclose(numpy_path.masses, compiled.masses, rtol=0, atol=1e-12)
    assert np.array_equal(numpy_path.decisions(), compiled.decisions())
    assert numpy_path.updates == compiled.updates > 0


@pytest.mark.usefixtures("outside_rules")
def test_a_registered_rule_maps_in_a_run_from_a_world_dict() -> None:
    world = {"name": "outside rule", "arena": {"width": 6.0, "height": 4.0},
             "start": {"x": 1.0, "y": 2.0}, "goal": {"x": 5.0, "y": 2.0},
             "walls": [{"points": [[3.0, 0.2], [3.0, 1.4]]}],
             "grid": {"cell_size": 0.4, "rule": "test_mean"}, "limits": {"max_time": 20.0}}
    r = sim.run(world_from_dict(world))
    assert r.rule == "test_mean" and r.steps > 0
    # The grid really fused by the mean: one reading into a fresh grid, by hand.
    grid = EvidenceGrid(width_m=6.0, height_m=4.0, cell_size_m=0.4, rule="test_mean")
    poses, ranges = np.array([[1.0, 2.0, 0.0]]), np.array([1.5])
    grid.update(poses, ranges)
    rows, cols = grid.beam_cells(1.0, 2.0, 0.0, reach_m=grid.reach_m(1.5))
    changed = np.zeros(grid.shape, dtype=bool)
    changed[rows, cols] = True
    m = grid.masses
    assert np.all(m[~changed] == evidence.VACUOUS)
    touched = m[changed & ~np.all(m == evidence.VACUOUS, axis=-1)]
    assert len(touched) and np.all(touched[:, 2] >= 0.5 - 1e-12)  # the mean keeps half of U


def test_an_unknown_rule_in_a_world_names_the_known_ones() -> None:
    world = {"name": "w", "arena": {"width": 4.0, "height": 4.0}, "start": {"x": 1.0, "y": 1.0},
             "grid": {"rule": "dsmhh"}}
    with pytest.raises(WorldError, match=r"grid\.rule: unknown fusion rule 'dsmhh'; did you "
                                         r"mean 'dsmh'\?"):
        world_from_dict(world)


# --- a rule from outside with its own compiled twin ---------------------------------------------


MEAN_CALLS: list[int] = []


def counted_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The toy mean rule's numpy function, counting its calls."""
    MEAN_CALLS.append(len(np.atleast_2d(a)))
    return averaging(a, b)


@numba.njit
def mean_kernel(ae, ao, au, be, bo, bu):
    """The toy mean rule's compiled twin, one cell."""
    return 0.5 * (ae + be), 0.5 * (ao + bo), 0.5 * (au + bu)


@pytest.fixture
def twinned_mean() -> Iterator[evidence.RuleSpec]:
    # One registration each, the only place either rule is named: the spec is the whole rule.
    spec = evidence.register_rule("test_mean_twin", f"{__name__}:counted_mean",
                                  aliases=("test_mean_alias",), kernel=f"{__name__}:mean_kernel",
                                  conflict="normalise")
    evidence.register_rule("test_mean_numpy", counted_mean, conflict="normalise")
    yield spec
    evidence.RULES.unregister("test_mean_twin")
    evidence.RULES.unregister("test_mean_numpy")


def test_a_rule_registered_with_a_kernel_runs_compiled_in_combine_and_the_grid(
        twinned_mean: evidence.RuleSpec) -> None:
    rng = np.random.default_rng(8)
    w = rng.random((2, 300, 3))
    prev, new = w / w.sum(axis=-1, keepdims=True)
    MEAN_CALLS.clear()
    fast = evidence.combine(prev, new, "test_mean_alias")  # 300 cells: the compiled pass
    pp, pn = evidence.plane_masses((300,)), evidence.plane_masses((300,))
    pp[...], pn[...] = prev, new
    planes = evidence.combine(pp, pn, "test_mean_twin")  # the planes layout's compiled pass
    assert MEAN_CALLS == []  # the kernel fused them, not the function
    np.testing.assert_allclose(fast, averaging(prev, new), rtol=0, atol=1e-15)
    np.testing.assert_allclose(planes, averaging(prev, new), rtol=0, atol=1e-15)
    evidence.combine(prev[:3], new[:3], "test_mean_twin")  # too few for the compiled pass
    assert MEAN_CALLS == [3]

    # The grid fuses by the kernel too, and caps committed mass as the spec's conflict says.
    kw = {"width_m": 8.0, "height_m": 6.0, "cell_size_m": 0.2,
          "model": evidence.InverseModel(kappa=1.0)}
    grid = EvidenceGrid(**kw, rule="test_mean_alias")
    numpy_path = EvidenceGrid(**kw, rule="test_mean_numpy")
    assert grid.rule == "test_mean_twin"
    assert grid.kappa == numpy_path.kappa == evidence.DEMPSTER_KAPPA_MAX
    assert EvidenceGrid(**kw, rule="dsmh").kappa == 1.0  # DSmH: no cap
    MEAN_CALLS.clear()
    for poses, ranges in ring_readings(5)[:6]:
        assert grid.update(poses, ranges) > 0
    assert MEAN_CALLS == []
    for poses, ranges in ring_readings(5)[:6]:
        numpy_path.update(poses, ranges)
    assert MEAN_CALLS  # the spec with no kernel ran its function
    np.testing.assert_allclose(grid.masses, numpy_path.masses, rtol=0, atol=1e-12)
    assert np.array_equal(grid.decisions(), numpy_path.decisions())

    # A world naming it by its alias holds the canonical name.
    world = world_from_dict({"name": "w", "arena": {"width": 4.0, "height": 4.0},
                             "start": {"x": 1.0, "y": 1.0}, "grid": {"rule": "test_mean_alias"}})
    assert world.grid.rule == "test_mean_twin"


def test_a_rule_spec_refuses_what_it_cannot_use() -> None:
    with pytest.raises(RegistryError, match="conflict 'moved': expected one of normalise"):
        evidence.RuleSpec(name="x", function=rules.dsmh, conflict="moved")  # type: ignore[arg-type]
    with pytest.raises(RegistryError, match="kernel 'x.y': expected 'package.module:attr'"):
        evidence.RuleSpec(name="x", function=rules.dsmh, kernel="x.y")
    with pytest.raises(RegistryError, match="already registered"):
        evidence.register_rule("test_shadow", rules.dsmh, aliases=("yager",))
    assert "test_shadow" not in evidence.RULES
    evidence.register_rule("test_plain_kernel", rules.dsmh, kernel=averaging)  # not compiled
    try:
        vacuous = np.tile(evidence.VACUOUS, (300, 1))
        with pytest.raises(RegistryError, match="'test_plain_kernel': kernel .* is not a numba"):
            evidence.combine(vacuous, vacuous, "test_plain_kernel")
    finally:
        evidence.RULES.unregister("test_plain_kernel")


# --- a controller from outside ------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ToGoalParams:
    speed_mps: float = 0.3


class ToGoal:
    """Turns toward the goal and drives at ``speed_mps``: a controller written outside."""

    name = "test_to_goal"
    params_class = ToGoalParams

    def __init__(self, **params: float) -> None:
        self.p = ToGoalParams(**params)

    def __call__(self, obs: control.Observation) -> control.Command:
        gx, gy = obs.goal_xy
        err = math.atan2(gy - obs.y_m, gx - obs.x_m) - obs.heading_rad
        err = (err + math.pi) % (2.0 * math.pi) - math.pi
        return control.Command(self.p.speed_mps if abs(err) < 0.3 else 0.0, 2.0 * err)


@pytest.fixture
def outside_controller() -> Iterator[None]:
    control.register("test_to_goal", f"{__name__}:ToGoal")
    yield
    control.CONTROLLERS.unregister("test_to_goal")


@pytest.mark.usefixtures("outside_controller")
def test_a_registered_controller_drives_a_world_and_its_params_are_checked() -> None:
    base = {"name": "outside controller", "arena": {"width": 6.0, "height": 4.0},
            "start": {"x": 1.0, "y": 1.0, "heading": 90.0}, "goal": {"x": 5.0, "y": 3.0},
            "grid": {"cell_size": 0.4}, "limits": {"max_time": 40.0}}
    world = world_from_dict({**base, "controller": {"type": "test_to_goal",
                                                     "params": {"speed_mps": 0.4}}})
    r = sim.run(world)
    assert r.controller == "test_to_goal" and r.outcome == "goal"
    assert r.path_length_m == pytest.approx(math.hypot(4.0, 2.0), rel=0.15)
    with pytest.raises(WorldError, match=r"controller\.params\.speed: unknown parameter of "
                                         r"'test_to_goal'; did you mean 'speed_mps'\?"):
        world_from_dict({**base, "controller": {"type": "test_to_goal",
                                                "params": {"speed": 0.4}}})


# --- a map format from outside ------------------------------------------------------------------


def read_ascii(path: Path) -> np.ndarray:
    """'#' blocked, '.' free, one row per line, row 0 the top."""
    rows = Path(path).read_text().split()
    return np.array([[ch == "#" for ch in row] for row in rows], dtype=bool)


def test_a_registered_map_format_is_chosen_by_its_extension(tmp_path: Path) -> None:
    maps.register_map_format("test_ascii", read_ascii, extensions=(".asciimap",))
    try:
        (tmp_path / "room.asciimap").write_text("######\n#....#\n#....#\n######\n")
        world = world_from_dict({"name": "ascii map", "arena": {"width": 6.0, "height": 4.0},
                                 "start": {"x": 1.5, "y": 1.5}, "goal": {"x": 4.5, "y": 2.5},
                                 "map": {"file": "room.asciimap"}}, base_dir=tmp_path)
        assert len(world.capsules()) > 4
        with pytest.raises(RegistryError, match="extension '.asciimap' is taken"):
            maps.register_map_format("test_ascii2", read_ascii, extensions=(".asciimap",))
    finally:
        maps.unregister_map_format("test_ascii")
    assert "test_ascii" not in maps.MAP_FORMATS
