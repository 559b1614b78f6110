"""The paths stage lies below world, control and benchmarks: it imports only the evidence's
contract, the compiled-code cache and the top-level modules."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "robosim"
#: What robosim.paths may import from robosim: the top-level modules, and these.
ALLOWED = {"robosim.evidence.base", "robosim._jit"}


def robosim_imports(path: Path) -> set[str]:
    """The robosim modules ``path`` imports (``from robosim import x`` counts as robosim.x)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "robosim":
                out |= {f"robosim.{a.name}" for a in node.names}
            elif node.module.startswith("robosim."):
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("robosim.")}
    return out


def allowed(module: str) -> bool:
    parts = module.split(".")
    top_level = len(parts) == 2 and (PACKAGE / f"{parts[1]}.py").is_file()
    return module in ALLOWED or top_level or module.startswith("robosim.paths")


def test_the_paths_stage_imports_nothing_above_it() -> None:
    files = sorted((PACKAGE / "paths").glob("*.py"))
    assert {p.stem for p in files} >= {"__init__", "base", "wavefront", "repair", "traversal"}
    bad = [f"{p.name} imports {m}" for p in files for m in sorted(robosim_imports(p))
           if not allowed(m)]
    assert not bad, bad
