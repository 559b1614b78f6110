"""Fusion rules, decisions and BetP: invariants, the notes' worked example, edge cases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosim import evidence
from robosim.evidence import EMPTY, OBSTACLE, UNKNOWN, combine, decide

RULES = ["dsmh", "yager", "dempster", "pcr5", "logodds"]
CATEGORICAL = [np.array(v, float) for v in ([1, 0, 0], [0, 1, 0], [0, 0, 1])]


@st.composite
def masses(draw):
    """A mass triple, including zeros and categorical masses (Dirichlet-like from 3 weights)."""
    w = draw(st.lists(st.one_of(st.just(0.0), st.floats(0.0, 1.0)), min_size=3, max_size=3))
    w = np.array(w)
    if w.sum() == 0.0:
        w[2] = 1.0
    return w / w.sum()


def assert_valid(m):
    assert np.all(np.isfinite(m))
    assert np.all(m >= 0.0) and np.all(m <= 1.0)
    np.testing.assert_allclose(m.sum(axis=-1), 1.0, atol=1e-9)


@pytest.mark.parametrize("rule", RULES)
@settings(max_examples=300, deadline=None)
@given(a=masses(), b=masses())
def test_fused_masses_are_valid(rule, a, b):
    assert_valid(combine(a, b, rule))


@pytest.mark.parametrize("rule", RULES)
@settings(max_examples=100, deadline=None)
@given(a=masses(), b=masses())
def test_commutative(rule, a, b):
    if rule == "logodds":
        # Commutative except where a previous cell is certain (p = 0 or 1) and the new reading
        # is clamped: compare only where both probabilities are strictly inside (0, 1).
        pa, pb = evidence.betp_occupied(a), evidence.betp_occupied(b)
        if not (0.02 <= pa <= 0.98 and 0.02 <= pb <= 0.98):
            return
    np.testing.assert_allclose(combine(a, b, rule), combine(b, a, rule), atol=1e-12)


@pytest.mark.parametrize("rule", ["dsmh", "dempster", "pcr5", "logodds"])
@settings(max_examples=100, deadline=None)
@given(a=masses())
def test_vacuous_is_neutral(rule, a):
    fused = combine(a, evidence.VACUOUS, rule)
    if rule == "logodds":
        # The Bayesian baseline keeps only BetP(O): neutral on the probability, up to the
        # log-odds bound (a certain cell comes back as 1 - 1e-6).
        np.testing.assert_allclose(evidence.betp_occupied(fused), evidence.betp_occupied(a),
                                   atol=1.01e-6)
    else:
        np.testing.assert_allclose(fused, a, atol=1e-12)


@pytest.mark.parametrize("rule", RULES)
def test_all_categorical_pairs(rule):
    for a, b in itertools.product(CATEGORICAL, repeat=2):
        assert_valid(combine(a, b, rule))


def test_dsmh_sends_total_conflict_to_unknown():
    np.testing.assert_allclose(combine([1, 0, 0], [0, 1, 0], "dsmh"), [0, 0, 1])


def test_dempster_total_conflict_is_vacuous_not_nan():
    out = combine([1, 0, 0], [0, 1, 0], "dempster")
    np.testing.assert_array_equal(out, [0.0, 0.0, 1.0])
    # One conflicting cell among others is handled cell by cell.
    prev = np.array([[1, 0, 0], [0.5, 0.2, 0.3]])
    new = np.array([[0, 1, 0], [0.1, 0.6, 0.3]])
    fused = combine(prev, new, "dempster")
    np.testing.assert_array_equal(fused[0], [0, 0, 1])
    assert_valid(fused)


def test_dsmh_not_associative():
    a, b, c = np.array([0.5, 0.1, 0.4]), np.array([0.1, 0.7, 0.2]), np.array([0.3, 0.3, 0.4])
    left = combine(combine(a, b), c)
    right = combine(a, combine(b, c))
    assert np.abs(left - right).max() > 1e-3


def _wall_then_free(rule):
    m = evidence.VACUOUS.copy()
    for _ in range(5):
        m = combine(m, [0.0, 0.6, 0.4], rule)
    wall = m.copy()
    return wall, combine(m, [0.9, 0.0, 0.1], rule)


@pytest.mark.parametrize(
    "rule, expected",
    [("dsmh", (0.009, 0.099, 0.892)), ("dempster", (0.084, 0.906, 0.009)),
     ("pcr5", (0.433, 0.566, 0.001))],
)
def test_worked_example_of_the_notes(rule, expected):
    wall, after = _wall_then_free(rule)
    np.testing.assert_allclose(wall, [0.0, 0.98976, 0.01024], atol=1e-5)  # (0, .99, .01)
    np.testing.assert_allclose(after, expected, atol=1.5e-3)  # the notes print 3 decimals


def test_worked_example_logodds():
    wall, after = _wall_then_free("logodds")
    assert evidence.betp_occupied(wall) == pytest.approx(1024 / 1025)  # logit 0.8 five times
    assert evidence.betp_occupied(after) == pytest.approx(0.982, abs=5e-4)
    assert decide(after) == OBSTACLE


def test_logodds_cell_never_frozen():
    m = evidence.VACUOUS.copy()
    for _ in range(200):
        m = combine(m, [0.0, 0.98, 0.02], "logodds")
    for _ in range(10):
        m = combine(m, [0.98, 0.0, 0.02], "logodds")
    assert evidence.betp_occupied(m) < 0.5  # strong free readings can still clear it


def test_probability_to_masses_round_trips():
    p = np.linspace(0, 1, 101)
    np.testing.assert_allclose(evidence.betp_occupied(evidence.probability_to_masses(p)), p,
                               atol=1e-15)


def test_decide_rule_and_ties():
    m = np.array([[0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.2, 0.2, 0.6], [0.5, 0.5, 0.0],
                  [0.4, 0.2, 0.4], [0.0, 0.5, 0.5]])
    np.testing.assert_array_equal(decide(m), [EMPTY, OBSTACLE, UNKNOWN, UNKNOWN, UNKNOWN, UNKNOWN])


def test_betp():
    assert evidence.betp_occupied([0.2, 0.3, 0.5]) == pytest.approx(0.55)


def test_broadcast_over_cells():
    prev = np.tile(evidence.VACUOUS, (4, 5, 1))
    out = combine(prev, [0.0, 0.6, 0.4])
    assert out.shape == (4, 5, 3)
    np.testing.assert_allclose(out[..., 1], 0.6)


@pytest.mark.parametrize(
    "bad", [[0.5, 0.5, 0.5], [np.nan, 0, 1], [-0.1, 0.1, 1.0], [1.2, -0.2, 0.0], [0.5, 0.5]]
)
def test_invalid_masses_rejected(bad):
    with pytest.raises(ValueError, match="prev"):
        combine(bad, evidence.VACUOUS)


def test_unknown_rule():
    with pytest.raises(ValueError, match="unknown fusion rule 'bayes'"):
        combine(evidence.VACUOUS, evidence.VACUOUS, "bayes")


def test_many_sequential_fusions_stay_normalised():
    rng = np.random.default_rng(3)
    for rule in RULES:
        m = np.tile(evidence.VACUOUS, (50, 1))
        for _ in range(200):
            w = rng.random((50, 3)) ** 3
            m = combine(m, w / w.sum(axis=1, keepdims=True), rule)
        assert np.abs(m.sum(axis=1) - 1.0).max() < 1e-12


#: Every registered rule with a compiled twin: each spec's twin is held to its twin_atol.
TWINNED = [name for name in evidence.RULES.names() if evidence.RULES.get(name).kernel]


@pytest.mark.parametrize("rule", TWINNED)
def test_compiled_whole_grid_path_matches_the_numpy_rules(rule):
    rng = np.random.default_rng(11)
    w = rng.random((2, 40, 30, 3)) ** 3
    w[:, :5] = np.eye(3)[rng.integers(0, 3, size=(2, 5, 30))]  # categorical cells too
    prev, new = w / w.sum(axis=-1, keepdims=True)
    fast = combine(prev, new, rule)  # 1200 same-shape cells: the compiled pass
    spec = evidence.RULES.get(rule)
    ref = spec.numpy_fn(prev, new)
    ref = np.clip(ref, 0, 1) / np.clip(ref, 0, 1).sum(axis=-1, keepdims=True)
    atol = spec.twin_atol
    np.testing.assert_allclose(fast, ref, atol=atol, rtol=0)
    out = np.empty_like(prev)
    assert combine(prev, new, rule, out=out) is out
    # The same cells stored as planes take the vectorised kernel: the same result.
    pp, pn, po = (evidence.plane_masses(prev.shape[:-1]) for _ in range(3))
    pp[...], pn[...] = prev, new
    assert combine(pp, pn, rule, out=po) is po
    np.testing.assert_allclose(po, ref, atol=atol, rtol=0)
    fresh = combine(pp, pn, rule)
    assert np.moveaxis(fresh, -1, 0).flags.c_contiguous  # a new out is stored as planes too
    np.testing.assert_allclose(fresh, ref, atol=atol, rtol=0)
    mixed = combine(pp, new, rule)  # one of each layout: still right (the numpy path)
    np.testing.assert_allclose(mixed, ref, atol=atol, rtol=0)


def test_the_built_in_rules_are_known_by_their_specs():
    specs = {name: evidence.RULES.get(name) for name in ("dsmh", "dempster", "pcr5", "logodds")}
    assert {n: (s.conflict, s.kernel is not None) for n, s in specs.items()} == {
        "dempster": ("normalise", True), "dsmh": ("ignorance", True),
        "logodds": ("none", True), "pcr5": ("redistribute", True)}
    assert evidence.RULES.get("yager") is specs["dsmh"] and specs["dsmh"].aliases == ("yager",)
    assert [n for n, s in specs.items() if s.caps_committed_mass] == ["dempster"]


def test_plane_masses_layout_and_fill():
    m = evidence.plane_masses((4, 5))
    assert m.shape == (4, 5, 3) and np.moveaxis(m, -1, 0).flags.c_contiguous
    np.testing.assert_array_equal(m[..., 2], 1.0)
    np.testing.assert_array_equal(m[..., :2], 0.0)


@pytest.mark.parametrize("layout", ["interleaved", "planes"])
def test_compiled_path_still_rejects_bad_masses(layout):
    prev = np.tile(evidence.VACUOUS, (500, 1))
    if layout == "planes":
        prev = evidence.plane_masses((500,))
    new = prev.copy() if layout == "interleaved" else evidence.plane_masses((500,))
    new[321] = [0.7, 0.7, 0.0]
    with pytest.raises(ValueError, match="new: masses must lie|new: masses must sum"):
        combine(prev, new)
    new[321] = [np.nan, 0.0, 1.0]
    with pytest.raises(ValueError, match="new: masses must be finite"):
        combine(prev, new)
    new[321] = evidence.VACUOUS
    prev[7] = [0.5, 0.2, 0.2]  # sums to 0.9
    with pytest.raises(ValueError, match="prev: masses must sum"):
        combine(prev, new)
