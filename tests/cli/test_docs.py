"""Every shell and Python block of README.md and docs/*.md runs as pasted.

Each page's blocks run in document order in a fresh temporary folder (the bundled worlds are
found by name): a shell block with ``bash -e``, a Python block in one Python process per page
(the blocks share their names, as when pasted into one session), a fenced YAML block whose first
line is ``# NAME.yaml`` written there as that file. A block passes when it exits with status 0;
a block written as a terminal session (``$ command`` lines, then what they print) must print
exactly that, with status 2 when what it prints is robosim's one-line error.

A block is a shell block when it is fenced as ``bash``/``sh``/``shell``, or is indented or
fenced without a language and starts with a command (``robosim``, ``python``, ``pip``...); a
Python block is fenced ``python``. Formulas, tables and printed output are no blocks of code.

``$DATA`` in a block stands for the benchmark data (``ROBOSIM_DATA``, else the checkout's
``../shared/datasets``); without them such blocks are left out and the page's test says so.
Blocks naming ``perf/`` or ``tests/`` are the checkout's scripts and run in the checkout;
``examples/`` is linked into the temporary folder.

An HTML comment on the line before a block, ``<!-- snippet: DIRECTIVE; DIRECTIVE -->``, says
how to treat it (invisible on the rendered page):

- ``synopsis``: a command's usage with its options in brackets: no code;
- ``skip: REASON``: not run (an install from the package index, a cluster);
  the last directive: the reason is the rest of the comment;
- ``measurement``: a long measurement, run only under ``pytest -m measurement``;
- ``ci: OLD => NEW``: by default the block runs with the text OLD replaced by NEW (a shorter
  measurement, e.g. ``--limit 20 => --limit 1``); under ``-m measurement`` it runs as written;
- ``needs: NAME``: left out, saying so, unless NAME is an importable module or a command.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: The first word of a line that makes an unlabelled block a shell command.
COMMANDS = {"robosim", "python", "python3", "pip", "git", "sqlite3", "dask", "cd", "nice"}
SHELL_LANGS = {"bash", "sh", "shell", "console"}
BLOCK_TIMEOUT_S = 900
MARK = re.compile(r"^\s*<!--\s*snippet:\s*(.*?)\s*-->\s*$")
FENCE = re.compile(r"^(\s*)(```+)\s*([\w+-]*)\s*$")


@dataclass
class Block:
    """One block of a page: where it starts (1-based line), what kind, its text and directives."""

    page: Path
    line: int
    kind: str  # "shell", "python" or "file"
    text: str
    skip: str = ""
    measurement: bool = False
    ci: list[tuple[str, str]] = field(default_factory=list)
    needs: list[str] = field(default_factory=list)

    @property
    def where(self) -> str:
        page = self.page.relative_to(ROOT) if self.page.is_relative_to(ROOT) else self.page.name
        return f"{page}:{self.line}"


def _first_word(text: str) -> str:
    for line in text.splitlines():
        words = line.split()
        while words and (words[0] == "$" or re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", words[0])):
            words = words[1:]  # a prompt, environment assignments
        if words:
            return words[0]
    return ""


def _directives(lines: list[str], start: int) -> str:
    """The snippet comment on the last non-blank line before line index ``start``, or ''."""
    k = start - 1
    while k >= 0 and not lines[k].strip():
        k -= 1
    m = MARK.match(lines[k]) if k >= 0 else None
    return m.group(1) if m else ""


def _block(page: Path, line: int, lang: str, text: str, marks: str) -> Block | None:
    if lang == "python":
        kind = "python"
    elif lang in SHELL_LANGS or (lang == "" and _first_word(text) in COMMANDS):
        kind = "shell"
    elif lang in ("yaml", "yml") and re.match(r"#\s*[\w./-]+\.ya?ml\b", text):
        kind = "file"
    else:
        return None
    b = Block(page, line, kind, text)
    marks, skip, reason = marks.partition("skip:")  # the reason is the rest, semicolons and all
    if skip:
        b.skip = reason.strip() or "(no reason given)"
    for d in filter(None, (s.strip() for s in marks.split(";"))):
        name, _, arg = d.partition(":")
        name, arg = name.strip(), arg.strip()
        if name == "synopsis":
            return None  # a command's usage, not a command
        if name == "measurement":
            b.measurement = True
        elif name == "ci":
            old, sep, new = arg.partition(" => ")
            assert sep and old in text, f"{page}:{line}: ci: {arg!r} does not apply"
            b.ci.append((old, new))
        elif name == "needs":
            b.needs.append(arg)
        else:
            raise AssertionError(f"{page}:{line}: unknown snippet directive {d!r}")
    return b


def blocks(page: Path) -> list[Block]:
    """The blocks of code of a page, fenced and indented, in order."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    in_list = False
    while i < len(lines):
        line = lines[i]
        m = FENCE.match(line)
        if m:
            indent, ticks, lang = len(m.group(1)), m.group(2), m.group(3).lower()
            j = i + 1
            while j < len(lines) and lines[j].strip() != ticks:
                j += 1
            text = "\n".join(s[indent:] for s in lines[i + 1:j]) + "\n"
            b = _block(page, i + 2, lang, text, _directives(lines, i))
            if b:
                out.append(b)
            i = j + 1
            continue
        if re.match(r"^\s*([-*]|\d+\.)\s", line):
            in_list = True
        elif not line.strip():
            pass
        elif not line.startswith(" "):
            in_list = False
        # An indented block: 4 columns past the text it sits in (6 inside a list item), after a
        # blank line.
        depth = 6 if in_list else 4
        if line.startswith(" " * depth) and line.strip() and (i == 0 or not lines[i - 1].strip()):
            j = i
            while j < len(lines) and (lines[j].startswith(" " * depth) or not lines[j].strip()):
                j += 1
            while not lines[j - 1].strip():
                j -= 1
            text = "\n".join(s[depth:] for s in lines[i:j]) + "\n"
            b = _block(page, i + 1, "", text, _directives(lines, i))
            if b:
                out.append(b)
            i = j
            continue
        i += 1
    return out


def data_folder() -> Path | None:
    env = os.environ.get("ROBOSIM_DATA")
    path = Path(env) if env else ROOT.parent / "shared" / "datasets"
    return path if path.is_dir() else None


def _available(name: str) -> bool:
    return importlib.util.find_spec(name) is not None or shutil.which(name) is not None


#: The Python process of a page: runs each block sent on stdin (a JSON line) in one namespace
#: and answers on what was its stdout; the blocks' own output goes to the files named.
DRIVER = r"""
import json, os, sys, traceback
answer = os.fdopen(os.dup(1), "w")
out = open(sys.argv[1], "w", buffering=1)
os.dup2(out.fileno(), 1)
sys.stdout = out
ns = {"__name__": "__main__"}
for request in sys.stdin:
    req = json.loads(request)
    try:
        exec(compile(req["code"], req["name"], "exec"), ns)
        res = {"ok": True}
    except BaseException:
        res = {"ok": False, "error": traceback.format_exc()}
    sys.stdout.flush(); sys.stderr.flush()
    answer.write(json.dumps(res) + "\n"); answer.flush()
"""


class Session:
    """A page's run: its temporary folder, its environment and its Python process."""

    def __init__(self, tmp: Path, data: Path | None) -> None:
        self.tmp = tmp
        (tmp / "docs" / "img").mkdir(parents=True)  # blocks that make the pages' figures
        (tmp / "examples").symlink_to(ROOT / "examples")
        bin_dir = str(Path(sys.executable).parent)
        self.env = {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
                    "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", "PYTHONUNBUFFERED": "1"}
        if data is not None:
            self.env["DATA"] = str(data)
        self.python: subprocess.Popen[str] | None = None
        self.python_out = tmp / ".python-out.txt"
        self.python_err = tmp / ".python-err.txt"

    def close(self) -> None:
        """End the page's Python process (its end of input lets it leave), killing it if stuck."""
        if self.python is not None:
            try:
                self.python.stdin.close()  # type: ignore[union-attr]
                self.python.wait(timeout=60)
            except (OSError, subprocess.TimeoutExpired):  # a dead process's pipe, or a hang
                self.python.kill()
                self.python.wait()
            self.python.stdout.close()  # type: ignore[union-attr]

    def run_python(self, b: Block, code: str) -> None:
        """Run a Python block in the page's process, after the page's earlier blocks."""
        if self.python is None:
            self.python = subprocess.Popen(
                [sys.executable, "-c", DRIVER, str(self.python_out)], cwd=self.tmp, env=self.env,
                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=self.python_err.open("w"), text=True)
        proc = self.python
        timer = threading.Timer(BLOCK_TIMEOUT_S, proc.kill)
        timer.start()
        try:
            proc.stdin.write(json.dumps({"code": code, "name": b.where}) + "\n")  # type: ignore[union-attr]
            proc.stdin.flush()  # type: ignore[union-attr]
            answer = proc.stdout.readline()  # type: ignore[union-attr]
        finally:
            timer.cancel()
        if not answer:
            pytest.fail(f"{b.where}: the Python process ended (killed after {BLOCK_TIMEOUT_S} s?)"
                        f"\n{self.python_err.read_text()[-3000:]}")
        res = json.loads(answer)
        if not res["ok"]:
            pytest.fail(f"{b.where}: the Python block failed:\n{code}\n{res['error']}"
                        f"\nstderr:\n{self.python_err.read_text()[-3000:]}")

    def run_shell(self, b: Block, script: str) -> None:
        """Run a shell block with ``bash -e``; it must exit 0."""
        cwd = ROOT if re.search(r"(^|\s)(perf|tests)/", script) else self.tmp
        if script.lstrip().startswith("$ "):
            self._run_transcript(b, script, cwd)
            return
        done = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", script], cwd=cwd,
                              env=self.env, capture_output=True, text=True,
                              timeout=BLOCK_TIMEOUT_S)
        assert done.returncode == 0, (
            f"{b.where}: exit status {done.returncode}:\n{script}\nstdout:\n{done.stdout[-3000:]}"
            f"\nstderr:\n{done.stderr[-3000:]}")

    def _run_transcript(self, b: Block, script: str, cwd: Path) -> None:
        """``$ command`` lines, each followed by what it prints (stdout, then stderr)."""
        steps: list[tuple[str, list[str]]] = []
        for line in script.splitlines():
            if line.startswith("$ "):
                steps.append((line[2:], []))
            else:
                steps[-1][1].append(line)
        for command, expected in steps:
            done = subprocess.run(["bash", "-c", command], cwd=cwd, env=self.env,
                                  capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S)
            printed = (done.stdout + done.stderr).rstrip("\n").splitlines()
            want = [s.rstrip() for s in expected]
            assert printed == want, f"{b.where}: `{command}` printed\n" + "\n".join(printed)
            error = bool(want) and want[0].startswith("robosim: error:")
            assert done.returncode == (2 if error else 0), (
                f"{b.where}: `{command}`: exit status {done.returncode}")


def run_page(page: Path, tmp: Path, *, full: bool) -> list[str]:
    """Run the page's blocks; the blocks left out, each with why."""
    data = data_folder()
    left_out: list[str] = []
    session = Session(tmp, data)
    try:
        for b in blocks(page):
            text = b.text
            if b.skip:
                continue  # listed by test_every_block_is_run_or_says_why
            if b.measurement and not full:
                left_out.append(f"{b.where}: a long measurement (run with -m measurement)")
                continue
            if not full:
                for old, new in b.ci:
                    text = text.replace(old, new)
            missing = [n for n in b.needs if not _available(n)]
            if missing:
                left_out.append(f"{b.where}: needs {', '.join(missing)}")
                continue
            if "$DATA" in text and data is None:
                left_out.append(f"{b.where}: needs the benchmark data ($DATA, ROBOSIM_DATA)")
                continue
            if b.kind == "file":
                name = re.match(r"#\s*([\w./-]+\.ya?ml)", text).group(1)  # type: ignore[union-attr]
                (tmp / name).parent.mkdir(parents=True, exist_ok=True)
                (tmp / name).write_text(text, encoding="utf-8")
            elif b.kind == "python":
                session.run_python(b, text)
            else:
                session.run_shell(b, text)
    finally:
        session.close()
    return left_out


def _pages_with_code() -> list[Path]:
    return [p for p in PAGES if any(not b.skip and b.kind != "file" for b in blocks(p))]


def _measurements_selected(config: pytest.Config) -> bool:
    return "measurement" in (config.option.markexpr or "")


@pytest.mark.parametrize("page", _pages_with_code(), ids=lambda p: p.name)
def test_page_blocks_run(page: Path, tmp_path: Path) -> None:
    """Every block of the page that is not a long measurement runs (shortened where it says so)."""
    left_out = run_page(page, tmp_path, full=False)
    if page.name == "api.md":
        out = (tmp_path / ".python-out.txt").read_text(encoding="utf-8").splitlines()
        assert out[0].startswith("goal ")
        assert any(line.startswith("dsmh [") for line in out)
        assert "goal" in out  # the controller written on the page reaches the goal of its room
        assert out[-1].startswith("with the mean rule: ") and out[-1].endswith(" mean")
    missing = [s for s in left_out if "$DATA" in s]
    if missing:
        pytest.skip("ran the others; left out: " + "; ".join(missing))


@pytest.mark.measurement
@pytest.mark.parametrize("page",
                         [p for p in PAGES if any(b.measurement or b.ci for b in blocks(p))],
                         ids=lambda p: p.name)
def test_page_blocks_run_in_full(page: Path, tmp_path: Path, request: pytest.FixtureRequest
                                 ) -> None:
    """The same with the long measurements as written (hours of CPU): ``pytest -m measurement``."""
    if not _measurements_selected(request.config):
        pytest.skip("long measurements: run with -m measurement")
    left_out = run_page(page, tmp_path, full=True)
    if left_out:
        pytest.skip("ran the others; left out: " + "; ".join(left_out))


def test_every_block_is_run_or_says_why() -> None:
    """A block never run says why, and they are few: the rest run above (or under -m measurement, or
    where what they need is installed)."""
    skipped = [f"{b.where}: {b.skip}" for p in PAGES for b in blocks(p) if b.skip]
    code = [b for p in PAGES for b in blocks(p) if b.kind != "file"]
    assert all(not s.endswith("(no reason given)") for s in skipped), skipped
    assert len(skipped) <= len(code) // 3, "\n".join(skipped)


def test_the_block_finder_sees_what_a_reader_sees(tmp_path: Path) -> None:
    """Fenced and indented blocks (in a list item too), directives, and what is no code."""
    page = tmp_path / "p.md"
    page.write_text(
        "# t\n\ntext\n\n    robosim worlds\n\n- item\n\n      python -c 'print(1)'\n\n"
        "<!-- snippet: measurement; ci: 0-9 => 0 -->\n"
        "```bash\nrobosim compare paper/07 --seeds 0-9\n```\n\n"
        "    mE = aE·bE\n\n```\nscene  outcome\n```\n\n```python\nx = 1\n```\n\n"
        "```yaml\n# w.yaml\nname: w\n```\n\n<!-- snippet: synopsis -->\n\n"
        "    robosim run WORLD [--seed N]\n\n<!-- snippet: skip: network -->\n\n"
        "    git clone x\n", encoding="utf-8")
    found = [(b.line, b.kind, b.text.strip(), b.measurement, b.ci, b.skip) for b in blocks(page)]
    assert found == [
        (5, "shell", "robosim worlds", False, [], ""),
        (9, "shell", "python -c 'print(1)'", False, [], ""),
        (13, "shell", "robosim compare paper/07 --seeds 0-9", True, [("0-9", "0")], ""),
        (23, "python", "x = 1", False, [], ""),
        (27, "file", "# w.yaml\nname: w", False, [], ""),
        (37, "shell", "git clone x", False, [], "network"),
    ]


def test_a_failing_block_fails_its_page(tmp_path: Path) -> None:
    """A Python block that raises, a command that exits 2, and a terminal session that prints
    other than the page shows, each fail the page's run."""
    page = tmp_path / "p.md"
    page.write_text("```python\nimport robosim\nrobosim.Trace\n```\n", encoding="utf-8")
    with pytest.raises(pytest.fail.Exception, match="AttributeError"):
        run_page(page, tmp_path / "run", full=False)
    page.write_text("    robosim run no/such/world\n", encoding="utf-8")
    (tmp_path / "run2").mkdir()
    with pytest.raises(AssertionError, match="exit status 2"):
        run_page(page, tmp_path / "run2", full=False)
    # A terminal session must print what the page says it prints.
    page.write_text("    $ robosim run paper/07 --set sonar.dropoutx=0.05\n"
                    "    robosim: error: something else\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="printed"):
        run_page(page, tmp_path / "run3", full=False)
