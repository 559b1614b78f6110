"""The paper's Table 1: its eleven scenes, its figures, and the table of ours beside them."""

from __future__ import annotations

from pathlib import Path

from robosim.errors import UsageError

#: The paper's Table 1: runtime in ms (None = failure) and the scene's description.
PAPER_TABLE1: dict[int, tuple[int | None, str]] = {
    1: (640, "Wall with a right angle: 2 (number)"),
    2: (375, "A wall with two right angles"),
    3: (328, "A straight wall"),
    4: (453, "A wall with a certain curved shape"),
    5: (328, "A straight wall; a wall with a right angle (adjacent)"),
    6: (313, "A straight wall; a wall with an angle of about 45 degrees (adjacent)"),
    7: (688, "A wall with a right angle; a Z-shaped wall"),
    8: (359, "A shallow U-shaped trap"),
    9: (469, "A shallow U-shaped trap"),
    10: (None, "A deep U-shaped trap"),
    11: (454, "A shallow U-shaped trap; a straight wall"),
}


def scene_files(folder: Path) -> dict[int, Path]:
    """The scene files ``NN_*.yaml`` of ``folder`` by number; ``UsageError`` if any is missing."""
    if not folder.is_dir():
        raise UsageError(f"--worlds-dir: {folder}: not a folder")
    found: dict[int, Path] = {}
    for p in sorted(folder.glob("*.yaml")):
        head = p.name.split("_", 1)[0]
        if head.isdigit() and int(head) in PAPER_TABLE1:
            found[int(head)] = p
    missing = sorted(set(PAPER_TABLE1) - set(found))
    if missing:
        raise UsageError(f"--worlds-dir: {folder}: no scene file for scene(s) "
                         f"{', '.join(map(str, missing))} (expected NN_name.yaml)")
    return found


def format_table1(rows: list[dict]) -> str:
    head = (f"{'scene':>5}  {'description':<62} {'outcome':<9} {'ours ms':>8} {'paper ms':>8} "
            f"{'steps':>6} {'path m':>7} {'coll':>4}")
    out = [head, "-" * len(head)]
    for r in rows:
        paper = "failure" if r["paper_runtime_ms"] is None else str(r["paper_runtime_ms"])
        out.append(f"{r['scene']:>5}  {r['description'][:62]:<62} {r['outcome']:<9} "
                   f"{r['runtime_ms']:>8.0f} {paper:>8} {r['steps']:>6} "
                   f"{r['path_length_m']:>7.2f} {r['collisions']:>4}")
    ours = sum(r["success"] for r in rows)
    paper = sum(r["paper_success"] for r in rows)
    agree = sum(r["success"] == r["paper_success"] for r in rows)
    ctrl = rows[0]["controller"] if rows else "?"
    out.append(f"succeeded: {ours} of {len(rows)} with {ctrl} (the paper: {paper} of "
               f"{len(PAPER_TABLE1)}, scene 10 failing); outcome as the paper's in {agree} of "
               f"{len(rows)}. Our runtime is wall-clock ms on this machine; the paper's was "
               f"measured on its own (unknown) hardware.")
    return "\n".join(out)
