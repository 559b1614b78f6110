"""The inverse sonar model, corrected and literal, on the paper's 80 cm cells."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosim.evidence.inverse_model import InverseModel, inverse_model

CELL = 0.8  # the paper's cells
EPS = 0.2


def m(d, r, **kw):
    kw.setdefault("eps", EPS)
    kw.setdefault("cell_size", CELL)
    return inverse_model(np.asarray(d, float), r, **kw)


def test_empty_zone_falls_quadratically():
    r = 2.0  # lo = 1.8
    out = m([0.0, 0.9, 1.8 - 1e-9], r)
    np.testing.assert_allclose(out[:, 0], [1.0, 0.75, 0.0], atol=1e-8)
    np.testing.assert_allclose(out[:, 1], 0.0)


def test_occupied_band_peaks_at_the_reading():
    out = m([1.8, 1.9, 2.0, 2.1, 2.2], 2.0)
    np.testing.assert_allclose(out[:, 1], [0.0, 0.75, 1.0, 0.75, 0.0], atol=1e-12)
    np.testing.assert_allclose(out[:, 0], 0.0)


def test_cells_beyond_the_band_that_reach_into_it():
    # d > hi = 2.2; s = d - 0.4 (h = half the 80 cm cell).
    out = m([2.3, 2.6, 2.8, 3.0], 2.0)
    # s = 1.9 (< lo? no: lo = 1.8, s in band) -> 1 - ((1.9-1.8)/0.4)^2 = 0.9375
    # s = 2.2 -> 1 - (0.4/0.4)^2 = 0; s = 2.4, 2.6 -> beyond: vacuous
    np.testing.assert_allclose(out[:, 1], [0.9375, 0.0, 0.0, 0.0], atol=1e-12)
    out = m([2.21], 2.0)  # s = 1.81 >= lo: inside the band
    assert out[0, 1] == pytest.approx(1 - (0.01 / 0.4) ** 2)
    out = m([2.25], 2.0, eps=0.02)  # hi = 2.02, s = 1.85 < lo = 1.98: spans the band
    assert out[0, 1] == 1.0


def test_kappa_caps_committed_mass():
    out = m([0.0, 2.0], 2.0, kappa=0.9)
    np.testing.assert_allclose(out[:, :2].max(axis=1), 0.9)
    np.testing.assert_allclose(out[:, 2], 0.1)


def test_literal_variant_uses_the_printed_constants():
    # Literal: s = d - 0.50; eq 7 = 1 - ((d - 0.25 - lo) / eps)^2, clamped at 0.
    d = np.array([2.25, 2.35, 2.45])
    lit = m(d, 2.0, variant="literal")
    # d = 2.25: s = 1.75 < lo -> eq 6: m_O = 1
    assert lit[0, 1] == 1.0
    # d = 2.35: s = 1.85 in band -> 1 - ((2.35 - 0.25 - 1.8) / 0.2)^2 = 1 - 2.25 < 0 -> 0
    assert lit[1, 1] == 0.0
    cor = m(d, 2.0)
    # corrected: s = d - 0.4 = 1.85, 1.95, 2.05 -> 1 - ((s - 1.8) / 0.4)^2
    np.testing.assert_allclose(cor[:, 1], 1 - ((d - 0.4 - 1.8) / 0.4) ** 2)


@pytest.mark.parametrize("r", [0.4, 0.8, 1.6, 2.4, 3.2, 4.0])  # the paper's ranges: 1-5 cells
def test_paper_ranges_both_variants_valid(r):
    d = np.linspace(0, 5, 501)
    for variant in ("corrected", "literal"):
        out = m(d, r, variant=variant)
        assert np.all(out >= 0) and np.all(out <= 1)
        np.testing.assert_allclose(out.sum(axis=1), 1.0, atol=1e-12)
        # Empty only before the band, occupied only at or after it.
        assert np.all(out[d >= r - EPS, 0] == 0)
        assert np.all(out[d < r - EPS, 1] == 0)


def test_no_echo_never_places_an_occupied_band():
    d = np.linspace(0, 6, 601)
    for r in (np.inf, 5.0, 7.0):
        out = m(d, r, max_range_m=5.0)
        assert np.all(out[:, 1] == 0.0)
        assert np.all(out[d >= 5.0 - EPS, 0] == 0.0)
        assert out[0, 0] == 1.0


def test_inf_needs_max_range():
    with pytest.raises(ValueError, match="max_range_m"):
        m([1.0], np.inf)


@pytest.mark.parametrize("bad", [np.nan, 0.0, -1.0])
def test_bad_readings_are_rejected(bad):
    with pytest.raises(ValueError, match="reading"):
        m([1.0], bad, max_range_m=5.0)


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError, match="eps"):
        m([1.0], 2.0, eps=0.0)
    with pytest.raises(ValueError, match="kappa"):
        m([1.0], 2.0, kappa=1.5)
    with pytest.raises(ValueError, match="variant"):
        m([1.0], 2.0, variant="printed")
    with pytest.raises(ValueError, match="d:"):
        m([-1.0], 2.0)
    with pytest.raises(ValueError, match="divergence"):
        InverseModel(divergence_rad=4.0)


@settings(max_examples=300, deadline=None)
@given(
    d=st.floats(0.0, 10.0),
    r=st.one_of(st.floats(1e-6, 10.0), st.just(np.inf)),
    eps=st.floats(0.01, 0.5),
    cell=st.floats(0.05, 1.0),
    kappa=st.floats(0.01, 1.0),
    variant=st.sampled_from(["corrected", "literal"]),
)
def test_masses_always_valid(d, r, eps, cell, kappa, variant):
    out = inverse_model(np.array([d]), r, eps=eps, cell_size=cell, kappa=kappa, variant=variant,
                        max_range_m=5.0)
    assert np.all(np.isfinite(out)) and np.all(out >= 0) and np.all(out <= 1)
    assert abs(out.sum() - 1.0) < 1e-12
