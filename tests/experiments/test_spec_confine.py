"""A sweep spec reads only inside its own folder (the ``ROBOSIM_ALLOW_MAP_OUTSIDE`` opt-in
aside), takes a world name literally when such a file exists, and bounds what a pattern walks."""

from __future__ import annotations

import glob
import os
from pathlib import Path

import pytest

from robosim.errors import SpecError
from robosim.experiments.spec import _pattern_files, load_sweep
from tests._cli import SMALL, one_line_error, robosim

SECRET = "top secret: not a world"


@pytest.fixture
def lab(tmp_path: Path) -> Path:
    """``tmp_path/spec/`` (the spec's folder, one world in it) beside ``tmp_path/other/`` (a
    world and files the spec must not reach)."""
    spec, other = tmp_path / "spec", tmp_path / "other"
    spec.mkdir()
    other.mkdir()
    (spec / "w.yaml").write_text(SMALL + "limits: {max_time: 1}\n")
    (other / "o.yaml").write_text(SMALL.replace("small", "outside") + "limits: {max_time: 1}\n")
    (other / "secret.txt").write_text(SECRET + "\n")
    return spec


def _spec(folder: Path, text: str) -> Path:
    p = folder / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, key", [
    ("worlds: [../other/o.yaml]\n", "worlds[0]"),
    ("worlds: [w.yaml, '{other}/o.yaml']\n", "worlds[1]"),
    ("worlds: [link.yaml]\n", "worlds[0]"),  # a link in the folder to a file outside
    ("worlds: ['../other/*.yaml']\n", "worlds[0]"),
    ("worlds: ['lnk/*.yaml']\n", "worlds[0]"),  # a link to a folder outside
    ("worlds: [w.yaml]\nset: {map.file: ['{other}/secret.txt']}\n", "set.map.file"),
    ("worlds: [w.yaml]\nset: {map: [{file: ../other/secret.txt}]}\n", "set.map"),
    ("movingai: {map: ../other/secret.txt, scen: x.scen}\n", "movingai.map"),
    ("barn: {file: ../other/secret.txt}\n", "barn.file"),
])
def test_a_spec_reads_nothing_outside_its_folder(lab, text, key, monkeypatch):
    other = lab.parent / "other"
    (lab / "link.yaml").symlink_to(other / "o.yaml")
    (lab / "lnk").symlink_to(other)
    s = _spec(lab, text.replace("{other}", str(other)))
    with pytest.raises(SpecError) as err:
        load_sweep(s)
    assert f": {key}: " in str(err.value) and "outside the spec file's folder" in str(err.value)
    assert "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in str(err.value) and SECRET not in str(err.value)
    if "secret" not in text:  # the opt-in lets the worlds outside in
        monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
        assert load_sweep(s).jobs


def test_the_command_says_it_in_one_line(lab):
    s = _spec(lab, f"worlds: [w.yaml]\nset: {{map.file: ['{lab.parent}/other/secret.txt']}}\n")
    p = robosim("sweep", str(s), "--store", str(lab / "r.db"))
    one_line_error(p, "set.map.file", "outside the spec file's folder")
    assert SECRET not in p.stderr and not (lab / "r.db").exists()


def test_a_world_name_is_taken_literally_when_the_file_exists(lab):
    (lab / "w[1].yaml").write_text(SMALL.replace("small", "bracketed") + "limits: {max_time: 1}\n")
    (lab / "w1.yaml").write_text(SMALL.replace("small", "plain one") + "limits: {max_time: 1}\n")
    jobs = load_sweep(_spec(lab, "worlds: ['w[1].yaml']\n")).jobs
    assert [j.params["world"] for j in jobs] == ["w[1].yaml"]
    assert jobs[0].world["name"] == "bracketed"
    # With no such file the name is a pattern: [1] is the character class.
    (lab / "w[1].yaml").unlink()
    jobs = load_sweep(_spec(lab, "worlds: ['w[1].yaml']\n")).jobs
    assert [j.world["name"] for j in jobs] == ["plain one"]


def test_a_pattern_from_the_root_is_refused_at_once(lab, monkeypatch):
    s = _spec(lab, "worlds: ['/**/*.x']\n")
    with pytest.raises(SpecError, match=r"worlds\[0\]: '/\*\*/\*\.x' lies outside"):
        load_sweep(s)
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    monkeypatch.setenv("ROBOSIM_MAX_GLOB_ENTRIES", "200")
    with pytest.raises(SpecError, match=r"visits more than 200 folder entries.*"
                                        r"ROBOSIM_MAX_GLOB_ENTRIES"):
        load_sweep(s)


def test_a_pattern_walks_a_bounded_number_of_entries(lab, monkeypatch):
    deep = lab / "many"
    deep.mkdir()
    for k in range(60):
        (deep / f"f{k}.txt").write_text("")
    s = _spec(lab, "worlds: ['**/w*.yaml']\n")  # not the spec itself
    assert [j.params["world"] for j in load_sweep(s).jobs] == ["w.yaml"]
    monkeypatch.setenv("ROBOSIM_MAX_GLOB_ENTRIES", "50")
    with pytest.raises(SpecError, match="visits more than 50 folder entries"):
        load_sweep(s)


@pytest.mark.parametrize("pattern", ["*.yaml", "**/*.yaml", "a/*/c?.yaml", "**", "a/**/*",
                                     "[ab]/**/*.yaml", "a/b/*", ".h*/*", "*/*/*"])
def test_patterns_match_what_glob_matches(tmp_path, pattern):
    for rel in ("x.yaml", "a/b/c1.yaml", "a/b/c2.txt", "a/d/c3.yaml", "b/e/f/g.yaml",
                ".hidden/h.yaml", "a/.h/i.yaml"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("")
    want = sorted(p for p in glob.glob(str(tmp_path / pattern), recursive=True)
                  if os.path.isfile(p))
    got = [str(p) for p in _pattern_files(pattern, tmp_path, "s.yaml", "worlds[0]")]
    assert got == want


@pytest.mark.parametrize("entry", ["worlds/w.yaml", "worlds/*.yaml"])
def test_a_spec_named_relative_to_the_working_directory_finds_its_worlds(tmp_path, entry,
                                                                         monkeypatch):
    """The spec's folder given relative (``robosim sweep specs/s.yaml``) is the base of its
    world entries once, not joined onto them twice."""
    (tmp_path / "specs" / "worlds").mkdir(parents=True)
    (tmp_path / "specs" / "worlds" / "w.yaml").write_text(SMALL + "limits: {max_time: 1}\n")
    (tmp_path / "specs" / "s.yaml").write_text(f"worlds: ['{entry}']\n")
    monkeypatch.chdir(tmp_path)
    jobs = load_sweep(Path("specs/s.yaml")).jobs
    assert [j.params["world"] for j in jobs] == ["worlds/w.yaml"]
