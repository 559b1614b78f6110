"""Fusing mass arrays by a named rule: the compiled pass where it applies, numpy otherwise."""

from __future__ import annotations

import numpy as np

from robosim.evidence.base import (
    DEFAULT_RULE,
    RULES,
    plane_masses,
    planes_of,
    validate_masses,
)


def combine(prev: np.ndarray, new: np.ndarray, rule: str = DEFAULT_RULE, *,
            out: np.ndarray | None = None) -> np.ndarray:
    """Fuse ``new`` into ``prev`` (both ``(..., 3)``, broadcastable) by ``rule``:
    ``dsmh`` (alias ``yager``), ``dempster``, ``pcr5`` or ``logodds``. Both are validated
    (``ValueError`` naming which is bad), as is the rule (a name or alias of ``RULES``).
    ``out``, if given, receives the result.

    Same-shape float64 arrays take a compiled single pass by the rule's compiled twin (its
    spec's ``kernel``, see ``robosim.evidence.kernels``: the same formulas, validation
    included), the faster when all of them (``out`` too) are stored as planes
    (:func:`plane_masses`); other inputs, and rules without a twin, the rule's numpy function.
    A new ``out`` is stored as planes when both inputs are."""
    spec = RULES.get(rule)
    a = np.asarray(prev, dtype=np.float64)
    b = np.asarray(new, dtype=np.float64)
    if out is not None:
        # An int array would take the masses truncated to zeros; a wrong shape, part of them.
        if not isinstance(out, np.ndarray) or out.dtype != np.float64:
            raise ValueError(f"out: expected a float64 array, got "
                             f"{getattr(out, 'dtype', type(out).__name__)}")
        try:
            want = np.broadcast_shapes(a.shape, b.shape)
        except ValueError:
            want = None  # validate_masses names the mismatch below
        if want is not None and out.shape != want:
            raise ValueError(f"out: expected shape {want}, got {out.shape}")
        if not out.flags.writeable:
            raise ValueError("out: is read-only")
    if a.ndim >= 1 and a.shape == b.shape and a.shape[-1] == 3 and a.size >= 3 * 64:
        from robosim.evidence import kernels  # lazily: numba compiles on first use only

        compiled = spec.kernel is not None
        same_out = out is None or (out.shape == a.shape and out.dtype == np.float64)
        pa, pb = planes_of(a), planes_of(b)
        po = None if out is None else planes_of(out)
        bad = None
        if compiled and same_out and pa is not None and pb is not None and (
                out is None or po is not None):
            if out is None:
                out = plane_masses(a.shape[:-1])
                po = planes_of(out)
            bad = kernels.combine_into(pa, pb, po, spec, 1e-9, planes=True)
        elif compiled and same_out and a.flags.c_contiguous and b.flags.c_contiguous and (
                out is None or out.flags.c_contiguous):
            if out is None:
                out = np.empty_like(a)
            bad = kernels.combine_into(a, b, out, spec, 1e-9)
        if bad is not None:
            if bad:  # let the numpy validation name the problem
                validate_masses(a, name="prev")
                validate_masses(b, name="new")
            return out
    a = validate_masses(a, name="prev")
    b = validate_masses(b, name="new")
    res = spec.numpy_fn(a, b)
    # Rounding can leave a sum 1 ± 1 ulp or a mass at -0.0: renormalise so the invariant is exact
    # enough (1e-12) for any number of sequential fusions.
    np.clip(res, 0.0, 1.0, out=res)
    res /= res.sum(axis=-1, keepdims=True)
    if out is not None:
        out[...] = res
        return out
    return res


