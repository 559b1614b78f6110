"""The package's layout holds what docs/architecture.md says: the stages import only upstream, no
import circles, no private names across subpackages, every module named on the page, nothing
heavy or noisy at import time."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "robosim"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> list[tuple[str, list[str], bool]]:
    """(module imported, names taken from it, at module level?) for each robosim import."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top = set(map(id, tree.body))
    # Imports under `if TYPE_CHECKING:` count too: a circle for the type checker is a circle.
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "robosim":
            out.append((node.module, [a.name for a in node.names], id(node) in top))
        elif isinstance(node, ast.Import):
            out.extend((a.name, [], id(node) in top) for a in node.names
                       if a.name.split(".")[0] == "robosim")
    return out


def all_modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def test_no_relative_imports_and_no_import_circles() -> None:
    mods = all_modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        rel = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level > 0]
        assert not rel, f"{m}: relative imports (write them absolute)"
        for target, names, _ in imports_of(path):
            # `from robosim.x import y` where y is a module: an edge to it; else to x.
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in mods]
            for dep in subs or [target]:
                if dep in mods and dep != m:
                    graph[m].add(dep)
    # Package __init__ modules re-export their submodules; an edge into one is an edge into
    # the stage, so circles through them count too (Tarjan's strongly connected components).
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, f"import circles: {cycles}"


def test_no_private_names_across_subpackages() -> None:
    def stage(mod: str) -> str:
        parts = mod.split(".")
        return parts[1] if len(parts) > 2 or (PACKAGE / parts[-1]).is_dir() else "(top)"

    bad = []
    for m, path in all_modules().items():
        for target, names, _ in imports_of(path):
            for n in names:
                if n.startswith("_") and stage(target) != stage(m):
                    bad.append(f"{m} imports {target}.{n}")
    assert not bad, bad


def test_importing_the_package_loads_nothing_heavy_and_prints_nothing() -> None:
    # (robosim.world does load numba: its walls are geometry's capsules, beside the ray caster.)
    code = ("import sys, robosim, robosim.evidence, robosim.control, robosim.sim; "
            "print(sorted(m for m in ('numba', 'pygame', 'pymunk') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout == "[]\n" and done.stderr == ""


#: The stages in import order: a module may import its own stage, the stages before it and the
#: top level's base modules (docs/architecture.md, "The stages, in import order").
STAGES = ["evidence", "sensing", "paths", "control", "world", "sim", "viz", "logs", "benchmarks",
          "experiments", "gym"]
#: Top-level modules every stage may use; they import only each other.
TOP_BASE = {"errors", "registry", "_jit", "geometry", "pioneer", "limits", "signals", "atomic",
            "outputs", "guard"}
#: Top-level modules at the edge: they may import anything, and no stage imports them.
TOP_EDGE = {"cli", "argtypes", "__main__", "__init__"}
ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"


def _place(mod: str) -> str:
    """The stage of a robosim module, or ``top:NAME`` for a top-level module."""
    parts = mod.split(".")
    if len(parts) == 1:
        return "top:__init__"
    if (PACKAGE / parts[1]).is_dir():
        return parts[1]
    return "top:" + parts[1]


def test_every_top_level_module_and_stage_is_placed() -> None:
    for m in all_modules():
        place = _place(m)
        assert (place in STAGES or place.removeprefix("top:") in TOP_BASE | TOP_EDGE), \
            f"{m}: not a stage of STAGES nor a known top-level module (docs/architecture.md)"


def test_stages_import_only_upstream() -> None:
    mods = all_modules()
    bad = []
    for m, path in mods.items():
        src = _place(m)
        for target, names, _ in imports_of(path):
            # `from robosim import pioneer` imports the module robosim.pioneer
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in mods]
            for dep in subs or [target]:
                _check_edge(m, src, dep, bad)
    assert not bad, bad


def _check_edge(m: str, src: str, target: str, bad: list[str]) -> None:
    """Append to ``bad`` when module ``m``, of place ``src``, may not import ``target``."""
    dst = _place(target)
    # The package itself (``import robosim`` for ``__version__``) is loaded by any import of a
    # submodule anyway, and loads nothing itself.
    if dst == src or src.removeprefix("top:") in TOP_EDGE or target == "robosim":
        return
    if dst.startswith("top:"):
        ok = dst.removeprefix("top:") in TOP_BASE
    elif src.startswith("top:"):
        ok = False  # a top-level base module imports no stage
    else:
        ok = STAGES.index(dst) < STAGES.index(src)
    if not ok:
        bad.append(f"{m} ({src}) imports {target} ({dst})")


def test_the_architecture_page_names_every_module_and_the_base_modules_exist() -> None:
    text = ARCHITECTURE.read_text(encoding="utf-8")
    rows = {}
    for line in text.splitlines():
        if line.startswith("| `robosim.") or line.startswith("| (top level"):
            cell = line.split("|")[1].strip()
            rows[cell] = line.split("|")[2]
    for stage in STAGES:
        assert f"`robosim.{stage}`" in rows, f"docs/architecture.md has no row for {stage}"
    top = " ".join(v for k, v in rows.items() if k.startswith("(top level"))
    missing = []
    for m in all_modules():
        parts = m.split(".")
        if len(parts) == 1:
            continue
        name = parts[-1]
        if (PACKAGE / parts[1]).is_dir():
            if name == parts[1]:
                continue  # the subpackage's __init__
            cell = rows.get(f"`robosim.{parts[1]}`", "")
        else:
            cell = top
        if f"`{name}`" not in cell:
            missing.append(m)
    assert not missing, f"modules docs/architecture.md does not name in their row: {missing}"
    intro = text.split("```")[0]
    claimed = re.findall(r"`(\w+)`", intro.split("small `base` module")[1].split(";")[0])
    assert claimed, "the page no longer says which stages hold a base module"
    for stage in claimed:
        assert (PACKAGE / stage / "base.py").is_file(), f"{stage} has no base module"
