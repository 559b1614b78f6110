"""perf.study_localize at a tiny size: a patrol drives at least its length, and the
three replays report what the study prints."""

from __future__ import annotations

import math

from perf.study_localize import MODES, cached_patrol, measure, relative


def test_patrol_is_as_long_as_asked_and_cached(tmp_path):
    w, _, poses, ranges, _ = cached_patrol("paper/03", min_path_m=1.0, cache=tmp_path)
    path = sum(math.hypot(*relative(a, b)[:2]) for a, b in zip(poses, poses[1:], strict=False))
    assert path >= 1.0 and len(poses) == len(ranges)
    assert poses[0] == w.start_pose
    again = cached_patrol("paper/03", min_path_m=1.0, cache=tmp_path)
    assert again[2] == poses and all((a == b).all() for a, b in zip(again[3], ranges, strict=True))


def test_measure_reports_every_mode():
    res = measure(worlds="paper/03", seeds=2, min_path_m=2.0, every_m=1.0)
    row = res["worlds"]["paper/03"]
    assert set(MODES) <= set(row)
    for mode in MODES:
        assert len(row[mode]) == 2
        for r in row[mode]:
            assert len(r["marks_m"]) >= 2 and r["final_m"] >= 0.0
            assert (r["tries"] > 0) == (mode != "odometry")
    # Dead reckoning with two different draws ends in two different places.
    assert row["odometry"][0]["final_m"] != row["odometry"][1]["final_m"]
