"""Every key of a sweep spec validated when the spec is read: types, ranges, whole numbers
within SQLite's 64 bits (seeds, ``movingai.limit``, any ``set`` value), unknown keys with a
did-you-mean; one message naming the spec file and the key. The spec's other key messages are
in test_sweep.py (``test_a_bad_spec_is_one_message_naming_the_file_and_key``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from robosim.errors import SpecError, UsageError
from robosim.experiments import spec as spec_module
from robosim.experiments.spec import load_sweep

W = "name: s\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\nlimits: {max_time: 2}\n"
BIG = "100000000000000000000000"


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "w.yaml").write_text(W)
    return tmp_path


@pytest.mark.parametrize("text, key, needle", [
    ("worlds: [w.yaml]\nseed: [1]\n", "seed", "unknown key; did you mean 'seeds'?"),
    ("worlds: [w.yaml]\nmovingai: {map: m.map, scen: m.scen, limt: 3}\n", "movingai.limt",
     "did you mean 'limit'?"),
    (f"worlds: [w.yaml]\nmovingai: {{map: m.map, scen: m.scen, limit: {BIG}}}\n",
     "movingai.limit", "less than or equal to 9223372036854775807"),
    ("worlds: [w.yaml]\nmovingai: {map: m.map, scen: m.scen, limit: 3.0}\n", "movingai.limit",
     "should be a valid integer"),
    ("worlds: [w.yaml]\nmovingai: {map: m.map, scen: m.scen, limit: true}\n",
     "movingai.limit", "should be a valid integer"),
    ("worlds: [w.yaml]\nseeds: [9223372036854775808]\n", "seeds",
     "expected seeds >= 0 within 64 bits"),
    ("worlds: [w.yaml]\nseeds: '0-9223372036854775808'\n", "seeds",
     "expected seeds like '0-9'"),
    (f"worlds: [w.yaml]\nset: {{sonar.dropout: [{BIG}]}}\n", "set.sonar.dropout",
     "a whole number beyond the 64 bits the store holds"),
    (f"worlds: [w.yaml]\nset: {{walls: [[{{circle: {{center: [1, {BIG}], radius: 0.1}}}}]]}}\n",
     "set.walls", "a whole number beyond the 64 bits the store holds"),
    ("worlds: [w.yaml]\nset: {sonar.dropout: [.nan]}\n", "set.sonar.dropout",
     "expected a finite number"),
    ("worlds: [w.yaml]\nset: {limits.max_time: [1.0, .inf]}\n", "set.limits.max_time",
     "expected a finite number"),
    ("worlds: [w.yaml]\nset: {sonar.dropout: 0.1}\n", "set.sonar.dropout",
     "should be a valid list"),
    ("worlds: [w.yaml]\nset: {1: [0.1]}\n", "set", "key 1 (int): a key must be text"),
    ("worlds: [w.yaml]\n1: [0.1]\n", "key 1 (int)", "a key must be text"),
    ("worlds: [w.yaml]\ncontrollers: []\n", "controllers", "at least 1 item"),
    ("worlds: [w.yaml]\ncontrollers: [planer]\n", "controllers", "did you mean 'planner'?"),
    ("worlds: [w.yaml]\nrules: [1]\n", "rules[0]", "should be a valid string"),
    ("worlds: w.yaml\n", "worlds", "should be a valid list"),
    ("barn: {file: b.npz, worlds: 5}\n", "barn.worlds", "should be a valid string"),
    ("barn: b.npz\n", "barn", "expected a mapping"),
    ("worlds: [w.yaml]\nbarn: {file: '', worlds: '1'}\n", "barn.file", "at least 1 character"),
])
def test_each_key_is_checked_and_named(folder, text, key, needle):
    path = folder / "s.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as err:
        load_sweep(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {key}: ") and needle in msg and "\n" not in msg, msg


def test_good_values_at_the_64_bit_edge_are_taken(folder):
    path = folder / "s.yaml"
    path.write_text("worlds: [w.yaml]\nseeds: [9223372036854775807]\n"
                    "set: {sonar.dropout: [0.0, 0.5]}\n")
    sweep = load_sweep(path)
    assert [j.params["sonar.dropout"] for j in sweep.jobs] == [0.0, 0.5]
    assert {j.params["seed"] for j in sweep.jobs} == {2**63 - 1}


def test_a_bad_value_is_named_before_the_product_is_checked(folder, monkeypatch):
    """A product of 10^4 combinations whose last key's second value is wrong: the values are
    checked one by one (as many as there are values) before any combination of them."""
    seen: list[int] = []
    check = spec_module._check_sets

    def counting(bw, combos, *args, **kwargs):
        seen.append(len(combos))
        return check(bw, combos, *args, **kwargs)

    monkeypatch.setattr(spec_module, "_check_sets", counting)
    values = ", ".join(f"{0.01 * k:.2f}" for k in range(10))
    path = folder / "s.yaml"
    path.write_text("worlds: [w.yaml]\nset: {"
                    f"sonar.dropout: [{values}], sonar.noise_std: [{values}], "
                    f"limits.max_time: [{', '.join(str(k + 1) for k in range(10))}], "
                    "sonar.noise_prop: [0.01, -1.0]}\n")
    with pytest.raises(SpecError, match=r"set\.sonar\.noise_prop: -1\.0: sonar\.noise_prop"):
        load_sweep(path)
    assert seen == [32]  # 10 + 10 + 10 + 2 values, not their product of 2,000


def test_barn_world_numbers_are_read_by_the_one_parser():
    from robosim.benchmarks.barn_bench import parse_worlds

    class Set:  # what parse_worlds reads of a BARN set
        world_ids = [0, 8]

        def __len__(self) -> int:
            return 2

        def index_of(self, n: int) -> int:
            return self.world_ids.index(n)

    assert parse_worlds("0-8", Set(), option="barn.worlds") == [0, 1]
    for text in ("0_8", "٨", "1" * 30):
        with pytest.raises(UsageError, match="barn.worlds: .* is not a world number"):
            parse_worlds(text, Set(), option="barn.worlds")
