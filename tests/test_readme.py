"""The README as a newcomer uses it: every command block runs as pasted, and names what it makes.

A command block is a fenced block of language ``bash``. Each one runs on its own, in a fresh bash
(``set -e -o pipefail``) that has sourced ``tools/env.sh`` (the README says every block starts in
such a shell, from the repository's root), with a time bound, in a DDS domain of its own
(rrr3_bringup.isolation, one per block) and in a folder of its own: a temporary folder holding
links to the repository's ``tools/``, ``src/``, ``ros2_ws/`` (and ``.venv/``), so that the
block's relative paths resolve as from the root and what it writes (``results/...``) stays out of
the checkout. The block must exit 0 and leave none of its background jobs running (its shell
kills those at its end and says so).

What a block says it makes is checked after it ran, from its comments:

* ``# writes PATH, PATH``: each path (relative to the root) exists and is not empty;
* ``# prints "TEXT"``: TEXT is in the block's output (stdout and stderr).

A block that is not run says so in its first line, visibly, with a reason:

* ``# not run by tests/test_readme.py: REASON``: never run (the suite itself, a set-up);
* ``# needs CMD: REASON``: run only where the command CMD exists (a full ROS 2 install).

Besides: the README has at most 200 lines, links every page of docs/, names only paths that
exist, and neither it, docs/ nor the code, configurations and tests cite issues by number.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
from pathlib import Path
from typing import NamedTuple

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: the most lines the README may have
MAX_LINES = 200
#: wall-time bound of one block [s] (a 2 s cell run takes 20-40 s on a loaded 2-core machine)
BLOCK_TIMEOUT_S = 600.0
#: fence languages that hold commands, and those that hold none
COMMAND_LANGUAGES = ("bash",)
OTHER_LANGUAGES = ("text", "yaml")
#: what a block's work folder links to in the repository
LINKED = ("tools", "src", "ros2_ws", ".venv")

#: the line a block's shell prints when its own background jobs still run at its end
LEFT_RUNNING = "README test: jobs still running at the end of the block:"
#: at the block's end its shell kills its own jobs still running (SIGKILL) and fails (exit 3);
#: a job that keeps the output pipe open would otherwise hold the test until the time bound
END_TRAP = ("trap 'r=$?; j=$(jobs -pr); if [ -n \"$j\" ]; then echo \"" + LEFT_RUNNING
            + " $j\"; kill -KILL $j; [ $r -eq 0 ] && r=3; fi; exit $r' EXIT")
NOT_RUN = re.compile(r"^# not run by tests/test_readme\.py: (?P<reason>\S.*)$")
NEEDS = re.compile(r"^# needs (?P<command>[\w.-]+): (?P<reason>\S.*)$")
WRITES = re.compile(r"#.*\bwrites (?P<paths>[\w./-]+(?:, [\w./-]+)*)\s*$")
PRINTS = re.compile(r'#.*\bprints "(?P<text>[^"]+)"')
ISSUE_NUMBER = re.compile(r"\b[Ii]ssues? [0-9]+")
#: where no "issue N" may stand: the folders (their text files, by suffix) and single files
HISTORY_FREE_DIRS = ("docs", "src", "tests", "tools", "bench", "requirements", ".ci")
HISTORY_FREE_FILES = ("README.md", "Makefile", "ruff.toml", "mypy.ini")
TEXT_SUFFIXES = (".md", ".py", ".yaml", ".yml", ".msg", ".sh", ".txt", ".in", ".cfg", ".toml",
                 ".ini", ".xml", ".json", ".cmake")


class Block(NamedTuple):
    """A command block: where it starts in the README (1-based line of its first command line),
    its text, and what its comments say."""

    line: int
    text: str
    not_run: str
    needs: str
    writes: tuple[str, ...]
    prints: tuple[str, ...]


def _fences(text: str) -> list[tuple[int, str, str]]:
    """(first line, language, body) of every fenced block of ``text``."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = re.match(r"^```(\S*)\s*$", lines[i])
        if m is None:
            i += 1
            continue
        start, body = i + 2, []
        i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        if i == len(lines):
            raise AssertionError(f"README.md:{start - 1}: a fenced block that never ends")
        out.append((start, m.group(1), "\n".join(body) + "\n"))
        i += 1
    return out


def command_blocks(text: str) -> list[Block]:
    """The command blocks of a README's ``text``; a fence of another language than
    COMMAND_LANGUAGES and OTHER_LANGUAGES (none included) is an error."""
    blocks = []
    for line, lang, body in _fences(text):
        if lang not in COMMAND_LANGUAGES:
            assert lang in OTHER_LANGUAGES, (
                f"README.md:{line - 1}: fence language {lang!r}: a command block is ``` bash, "
                f"anything else one of {OTHER_LANGUAGES}")
            continue
        first = body.splitlines()[0] if body.strip() else ""
        not_run, needs = NOT_RUN.match(first), NEEDS.match(first)
        writes: list[str] = []
        prints: list[str] = []
        for ln in body.splitlines():
            if (m := WRITES.search(ln)) is not None:
                writes.extend(m.group("paths").split(", "))
            prints.extend(m.group("text") for m in PRINTS.finditer(ln))
        blocks.append(Block(line, body, not_run.group("reason") if not_run else "",
                            needs.group("command") if needs else "", tuple(writes),
                            tuple(prints)))
    return blocks


BLOCKS = command_blocks(README.read_text(encoding="utf-8"))


def _blocks_id(block: Block) -> str:
    return f"line{block.line}"


def test_the_readme_is_short():
    """At most MAX_LINES lines."""
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"README.md has {n} lines, at most {MAX_LINES}"


def test_the_readme_has_command_blocks_and_names_what_they_make():
    """The runnable blocks name outputs to check: a README whose blocks claimed nothing would
    pass on exit codes alone."""
    runnable = [b for b in BLOCKS if not b.not_run]
    assert len(runnable) >= 5, [b.line for b in BLOCKS]
    assert sum(len(b.writes) + len(b.prints) for b in runnable) >= 5


def test_a_marker_comes_with_a_reason():
    """A marker line that does not parse (no reason, a misspelling) would run a block meant to be
    skipped, or name no reason: each comment of that kind is a marker that parses."""
    for b in BLOCKS:
        first = b.text.splitlines()[0]
        if "test_readme" in first or first.startswith("# needs"):
            assert b.not_run or b.needs, f"README.md:{b.line}: {first!r} is not a marker"


def test_the_readme_links_every_page_of_the_docs_and_names_only_paths_that_exist():
    """Every docs/*.md is linked; every repository path it names (links, `docs/...`) exists."""
    text = README.read_text(encoding="utf-8")
    pages = sorted(p.relative_to(REPO).as_posix() for p in (REPO / "docs").glob("*.md"))
    unlinked = [p for p in pages if f"]({p})" not in text]
    assert not unlinked, f"docs pages the README does not link: {unlinked}"
    named = set(re.findall(r"\]\(([^)#\s]+)\)", text))
    named |= {p for p in re.findall(r"`([^`\s]+)`", text)
              if p.split("/")[0] in ("docs", "src", "tools", "tests", "bench", "requirements")}
    missing = sorted(p for p in named if not (REPO / p).exists())
    assert not missing, f"paths the README names that do not exist: {missing}"


def _history_free_files() -> list[Path]:
    files = [REPO / name for name in HISTORY_FREE_FILES if (REPO / name).is_file()]
    for d in HISTORY_FREE_DIRS:
        files += sorted(p for p in (REPO / d).rglob("*")
                        if p.is_file() and p.suffix in TEXT_SUFFIXES
                        and "__pycache__" not in p.parts and not p.name.startswith("."))
    return files


def test_no_issue_numbers_in_the_readme_the_docs_or_the_code():
    """History belongs in git: no "issue N" in README.md, docs/, the packages (code, YAML,
    messages), the tests, tools and benches."""
    files = _history_free_files()
    assert README in files and len(files) > 100, len(files)  # the walk found the tree
    found = [f"{p.relative_to(REPO)}:{i}: {m.group(0)}"
             for p in files
             for i, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(),
                                      1)
             for m in ISSUE_NUMBER.finditer(line)]
    assert not found, found


def _work_folder(tmp: Path) -> Path:
    for name in LINKED:
        if (REPO / name).exists():
            (tmp / name).symlink_to(REPO / name)
    return tmp


def _own_domain_env() -> dict[str, str]:
    from rrr3_bringup.isolation import isolate

    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)
    isolate(environ=env)  # a free domain, locked for this test process's life
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


def run_block(text: str, work: Path, timeout_s: float = BLOCK_TIMEOUT_S) -> tuple[int, str]:
    """(exit code, output) of a block's ``text`` run as the module docstring says, in ``work``;
    past ``timeout_s`` its process group is killed and the test fails."""
    script = f"{END_TRAP}\nset -e -o pipefail\n. tools/env.sh\n{text}"
    proc = subprocess.Popen(["bash", "-c", script], cwd=work, env=_own_domain_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # not reaped yet: the group is still this block's
        out, _ = proc.communicate(timeout=30)
        pytest.fail(f"still running after {timeout_s:.0f} s (killed); output:\n{out[-4000:]}")
    return proc.returncode, out


@pytest.mark.parametrize("block", BLOCKS, ids=_blocks_id)
def test_the_command_block_runs_as_pasted(block: Block, tmp_path: Path):
    """The block exits 0 in its own folder and DDS domain and makes what it names (module doc)."""
    if block.not_run:
        pytest.skip(f"README.md:{block.line}: {block.not_run}")
    if block.needs and shutil.which(block.needs) is None:
        pytest.skip(f"README.md:{block.line}: needs {block.needs}, not on PATH")
    work = _work_folder(tmp_path)
    rc, out = run_block(block.text, work)
    where = f"README.md:{block.line}"
    assert LEFT_RUNNING not in out, f"{where}: left jobs of its own running (killed); " \
                                    f"output:\n{out[-4000:]}"
    assert rc == 0, f"{where}: exit {rc}; output:\n{out[-4000:]}"
    for path in block.writes:
        target = work / path
        assert target.exists(), f"{where}: names {path}, which it did not write; " \
                                f"output:\n{out[-3000:]}"
        assert target.is_dir() or target.stat().st_size > 0, f"{where}: {path} is empty"
    for text in block.prints:
        assert text in out, f"{where}: names the output {text!r}, not printed; " \
                            f"output:\n{out[-3000:]}"


def test_the_parser_reads_markers_and_expectations():
    """Markers, `# writes` and `# prints` as the module docstring says; a fence of an unknown
    language is refused, so that no command block escapes the test by its language."""
    text = ("```bash\n# not run by tests/test_readme.py: the reason\nmake x\n```\n\n"
            "```bash\n# needs ros2: a full install\nros2 launch a b\n```\n\n"
            "```bash\necho hi   # prints \"hi there\"\n"
            "touch a/b   # writes a/b, c/d.json\n```\n\n```yaml\nk: v\n```\n")
    blocks = command_blocks(text)
    assert [(b.not_run, b.needs) for b in blocks] == [("the reason", ""), ("", "ros2"), ("", "")]
    assert blocks[2].prints == ("hi there",) and blocks[2].writes == ("a/b", "c/d.json")
    assert blocks[2].line == 12  # its first line after the fence
    with pytest.raises(AssertionError, match="fence language 'python'"):
        command_blocks("```python\nprint(1)\n```\n")


def test_a_block_that_leaves_a_job_running_fails_and_the_job_is_killed(tmp_path: Path):
    """The end trap: a background job still running at the block's end is killed by the block's
    own shell, which exits 3 and says so; the output pipe closes at once."""
    rc, out = run_block("sleep 300 &\necho body done\n", _work_folder(tmp_path), timeout_s=60)
    assert rc == 3 and "body done" in out and LEFT_RUNNING in out, (rc, out)
    (tmp_path / "b").mkdir()
    rc, out = run_block("sleep 300 &\nfalse\n", _work_folder(tmp_path / "b"), timeout_s=60)
    assert rc == 1 and LEFT_RUNNING in out, (rc, out)
