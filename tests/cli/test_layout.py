"""The package's layout holds: no import circles, no private names across subpackages, nothing
heavy or noisy at import time."""

from __future__ import annotations

import ast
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
