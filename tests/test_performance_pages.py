"""The performance pages are the benchmarks' own output: machine named, command given, no paths.

Each ``benchmarks/bench_<name>.py --write`` writes ``docs/performance-<name>.md`` and its block
of ``docs/performance.md`` (``benchmarks/pages.py``); these checks fail for a page pasted by hand
or one that names a machine's own folders.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("performance-*.md"))
MACHINE_PATH = re.compile(r"(?<![\w.])(/work|/home|/tmp|/Users|/root|[A-Z]:\\)")


def test_every_benchmark_page_exists_and_has_a_writer() -> None:
    names = {p.stem.removeprefix("performance-") for p in PAGES}
    assert {"model", "emulator", "planner", "gcs", "relay", "sweep"} <= names
    for name in names:
        script = ROOT / "benchmarks" / f"bench_{name}.py"
        assert script.is_file(), f"{name}: no benchmarks/bench_{name}.py writes this page"
        assert '"--write"' in script.read_text(encoding="utf-8"), f"{script.name}: no --write"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_page_names_its_command_and_machine_and_no_machine_path(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    name = page.stem.removeprefix("performance-")
    assert f"python benchmarks/bench_{name}.py" in text
    assert "--write" in text
    machine = next(ln for ln in text.splitlines() if ln.startswith("Machine: CPU "))
    for fact in ("cores ", "Python ", "NumPy ", "numba ", "load average at start "):
        assert fact in machine, f"{page.name}: the machine line lacks {fact.strip()!r}"
    assert not MACHINE_PATH.search(text), f"{page.name}: {MACHINE_PATH.search(text).group(0)!r}"


def test_overview_holds_one_generated_block_per_page() -> None:
    text = (DOCS / "performance.md").read_text(encoding="utf-8")
    assert not MACHINE_PATH.search(text)
    for page in PAGES:
        name = page.stem.removeprefix("performance-")
        begin, end = f"<!-- bench: {name} -->", f"<!-- /bench: {name} -->"
        assert text.count(begin) == 1 and text.count(end) == 1, name
        block = text[text.index(begin) : text.index(end)]
        assert f"python benchmarks/bench_{name}.py" in block and "| what | measured |" in block


def test_the_command_on_a_page_names_no_machine_folder() -> None:
    spec = importlib.util.spec_from_file_location("bench_pages", ROOT / "benchmarks" / "pages.py")
    assert spec is not None and spec.loader is not None
    pages = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pages)
    cmd = pages.command_line(
        "bench_faults.py",
        ["--seeds", "10", "--json", "/tmp/someone/raw.json", f"--out={ROOT}/docs/x.md", "rel/y"],
    )
    want = "python benchmarks/bench_faults.py --seeds 10 --json raw.json --out=docs/x.md rel/y"
    assert cmd == want
    assert not MACHINE_PATH.search(cmd)
