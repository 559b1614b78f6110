"""Compiled scalar twins of the fusion rules of :mod:`robosim.evidence`, for the hot loops.

:mod:`robosim.evidence.rules` holds the rules as readable, vectorised numpy functions (the
reference); these numba functions apply the same formulas one cell at a time, in a single pass over
memory, for the grid's beam update and for whole-grid fusion. Each rule's spec names its twin
(``RuleSpec.kernel``); the loops over cells are compiled once per rule with the twin inlined
(:func:`specialise`). Tests check every registered twin agrees with its function to the spec's
``twin_atol`` (1e-12 for these).

They are compiled with ``error_model="numpy"``: a division by zero gives inf or NaN instead of
raising, which removes a branch per division and lets LLVM schedule the loops freely (valid
masses never divide by zero; invalid ones are flagged by the validation in the same pass).
"""

from __future__ import annotations

import inspect
import math
import os
import re
import types
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numba
import numpy as np

from robosim._jit import njit
from robosim.errors import RegistryError
from robosim.evidence.rules import LOGODDS_L_MAX, LOGODDS_P_MAX, LOGODDS_P_MIN

if TYPE_CHECKING:
    from robosim.evidence.base import RuleSpec

#: Masses below this are flushed to 0 after each fusion (far above the subnormal range, ~2e-308;
#: far below anything that could change a decision).
TINY = 1e-200

_L_MAX = LOGODDS_L_MAX
_P_MIN, _P_MAX = LOGODDS_P_MIN, LOGODDS_P_MAX
# The logistic of -+LOGODDS_L_MAX: the log-odds sum l = logit(pa) + logit(pb), clamped to
# [-L, L], is the Bayes product pa pb / (pa pb + (1 - pa)(1 - pb)) clamped to these, with no
# logarithm (which keeps the loop vectorisable).
_PL_LO = 1.0 / (1.0 + math.exp(_L_MAX))
_PL_HI = 1.0 - _PL_LO


@njit(cache=True, error_model="numpy")
def _frac(num, den):
    return num / den if den > 0.0 else 0.0


# The rules' scalar twins, one cell each: the fused (me, mo, mu) before :func:`finish`. Each is
# named by its rule's spec (``robosim.evidence.base.RULES``) and inlined where it is called.
@njit(cache=True, error_model="numpy", inline="always")
def dsmh(ae, ao, au, be, bo, bu):
    """The scalar twin of ``rules.dsmh``."""
    me = ae * (be + bu) + au * be
    mo = ao * (bo + bu) + au * bo
    mu = au * bu + ae * bo + ao * be
    return me, mo, mu


@njit(cache=True, error_model="numpy", inline="always")
def dempster(ae, ao, au, be, bo, bu):
    """The scalar twin of ``rules.dempster`` (vacuous at total conflict)."""
    norm = 1.0 - (ae * bo + ao * be)
    if norm <= 0.0:
        return 0.0, 0.0, 1.0
    me = (ae * (be + bu) + au * be) / norm
    mo = (ao * (bo + bu) + au * bo) / norm
    mu = au * bu / norm
    return me, mo, mu


@njit(cache=True, error_model="numpy", inline="always")
def pcr5(ae, ao, au, be, bo, bu):
    """The scalar twin of ``rules.pcr5``."""
    me = ae * (be + bu) + au * be + _frac(ae * ae * bo, ae + bo) + _frac(be * be * ao, be + ao)
    mo = ao * (bo + bu) + au * bo + _frac(ao * ao * be, ao + be) + _frac(bo * bo * ae, bo + ae)
    mu = au * bu
    return me, mo, mu


@njit(cache=True, error_model="numpy", inline="always")
def logodds(ae, ao, au, be, bo, bu):
    """The scalar twin of ``rules.logodds``, in probability form: clamping l to +-L is clamping
    p to [P_LO, P_HI]."""
    pa = min(max(ao + 0.5 * au, _PL_LO), _PL_HI)
    pb = min(max(bo + 0.5 * bu, _P_MIN), _P_MAX)
    num = pa * pb
    p = min(max(num / (num + (1.0 - pa) * (1.0 - pb)), _PL_LO), _PL_HI)
    me = max(1.0 - 2.0 * p, 0.0)
    mo = max(2.0 * p - 1.0, 0.0)
    mu = 1.0 - me - mo
    return me, mo, mu


@njit(cache=True, error_model="numpy", inline="always")
def finish(me, mo, mu):
    """A rule kernel's (me, mo, mu) clipped to [0, 1] and renormalised, as ``evidence.combine``
    does."""
    # Only the lower clip is needed: with all three >= 0, each divided by their (correctly
    # rounded) sum is <= 1 exactly. It flushes masses below TINY to 0: a cell seen hundreds of
    # times holds masses that shrink geometrically, and subnormal floats cost the CPU ~100x.
    me = me if me >= TINY else 0.0
    mo = mo if mo >= TINY else 0.0
    mu = mu if mu >= TINY else 0.0
    s = me + mo + mu
    return me / s, mo / s, mu / s


def _unbound(ae, ao, au, be, bo, bu):
    raise RuntimeError("a rule template runs only as compiled by kernels.specialise")


#: What the templates below call as the rule's kernel; :func:`specialise` binds it per rule.
_rule = _unbound


@njit(cache=True, inline="always")
def decide(me, mo, mu):
    """The decision code of one cell; the scalar twin of ``evidence.decide``."""
    if mo > me and mo > mu:
        return 1
    if me > mo and me > mu:
        return 0
    return 2


@njit(cache=True, inline="always")
def _valid(e, o, u, atol):
    # Written as one branch-free expression so the loop below stays a straight pass; NaN fails
    # every comparison, so it is invalid too.
    return ((e >= -atol) & (o >= -atol) & (u >= -atol) & (e <= 1.0 + atol) & (o <= 1.0 + atol)
            & (u <= 1.0 + atol) & (abs(e + o + u - 1.0) <= atol))


_OPTS = {"cache": True, "error_model": "numpy", "boundscheck": False}


# The loops over cells are templates, compiled once per rule with the rule's kernel bound as the
# global ``_rule`` (:func:`specialise`): the kernel is a constant of each compiled loop, which is
# inlined and vectorises (a runtime rule code kept its branches in the loop: measured 0.26x
# against 0.60x of a copy for DSmH). Not closures made by a factory: numba keys the cache of a
# closure by its pickled cells, which hold a dispatcher that pickles differently in every
# process, so nothing would be reused; and not numba.literally(rule), whose dispatch retries
# every call (measured 25x slower here).
def combine_cells(a, b, out, atol):
    """Fuse rows of ``b (n, 3)`` into rows of ``a (n, 3)`` into ``out`` by the rule, validating
    both in the same pass; returns the number of invalid rows (0: ``out`` is the result).
    The interleaved layout: the compiler cannot vectorise its stride-3 loads."""
    bad = 0
    for k in range(a.shape[0]):
        ae, ao, au = a[k, 0], a[k, 1], a[k, 2]
        be, bo, bu = b[k, 0], b[k, 1], b[k, 2]
        bad += (not _valid(ae, ao, au, atol)) + (not _valid(be, bo, bu, atol))
        me, mo, mu = _rule(ae, ao, au, be, bo, bu)
        out[k, 0], out[k, 1], out[k, 2] = finish(me, mo, mu)
    return bad


def combine_planes(a, b, out, atol):
    """As :func:`combine_cells` for masses stored as planes, ``(3, n)``: the loads are
    contiguous, so the loop vectorises."""
    bad = 0
    for k in range(a.shape[1]):
        ae, ao, au = a[0, k], a[1, k], a[2, k]
        be, bo, bu = b[0, k], b[1, k], b[2, k]
        bad += (not _valid(ae, ao, au, atol)) + (not _valid(be, bo, bu, atol))
        me, mo, mu = _rule(ae, ao, au, be, bo, bu)
        out[0, k], out[1, k], out[2, k] = finish(me, mo, mu)
    return bad


_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
_VARIANTS: dict[tuple[Callable[..., Any], Any], Any] = {}


def _in_package(kernel: Any) -> bool:
    """Whether ``kernel`` is defined in robosim's own files (which the cache's stamp covers)."""
    try:
        path = os.path.realpath(inspect.getfile(getattr(kernel, "py_func", kernel)))
    except (TypeError, OSError):
        return False
    return path.startswith(_PACKAGE_DIR + os.sep)


def specialise(template: Callable[..., Any], spec: RuleSpec, **options: Any) -> Any:
    """``template`` (a plain function calling the global ``_rule``) compiled with numba's
    ``options`` and ``_rule`` bound to ``spec``'s kernel; made once per template and kernel.

    Cached on disk (``options["cache"]``) only for a kernel defined in the package: the cache's
    stamp covers the package's files, so an edit elsewhere would leave stale code in use."""
    kernel = spec.kernel_fn
    if kernel is None or not (hasattr(kernel, "py_func") or numba.config.DISABLE_JIT):
        # A plain function would fail deep inside numba's typing, naming neither rule nor kernel.
        raise RegistryError(f"fusion rule {spec.name!r}: kernel {spec.kernel!r} is not a "
                            "numba-compiled function (numba.njit)")
    key = (template, kernel)
    compiled = _VARIANTS.get(key)
    if compiled is None:
        glb = dict(template.__globals__)
        glb["_rule"] = kernel
        tag = re.sub(r"\W", "_", spec.name)
        fn = types.FunctionType(template.__code__, glb, f"{template.__name__}__{tag}")
        # The cache's files are named by the qualified name: one set per rule.
        fn.__qualname__ = f"{template.__qualname__}__{tag}"
        fn.__doc__ = template.__doc__
        opts = dict(options)
        opts["cache"] = bool(opts.get("cache")) and _in_package(kernel)
        compiled = _VARIANTS[key] = njit(**opts)(fn)
    return compiled


def combine_into(a: np.ndarray, b: np.ndarray, out: np.ndarray, spec: RuleSpec, atol: float,
                 *, planes: bool = False) -> int:
    """The compiled path of ``evidence.combine`` by ``spec`` (a rule with a kernel) for
    same-shape float64 arrays: C-contiguous ``(..., 3)``, or, with ``planes``, ``(3, ...)``
    C-contiguous (the three masses as planes). Returns the number of invalid rows (0: ``out``
    holds the result)."""
    if planes:
        run = specialise(combine_planes, spec, **_OPTS)
        return int(run(a.reshape(3, -1), b.reshape(3, -1), out.reshape(3, -1), atol))
    run = specialise(combine_cells, spec, **_OPTS)
    return int(run(a.reshape(-1, 3), b.reshape(-1, 3), out.reshape(-1, 3), atol))
