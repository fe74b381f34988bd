"""How a benchmark writes its page: the machine facts, the page, and its block of the overview.

Each ``bench_*.py`` measures, then calls :func:`write_page` with its page's Markdown and a few
headline rows: the page goes to ``docs/performance-<name>.md`` whole, and the headline rows replace
that benchmark's block in ``docs/performance.md`` (between ``<!-- bench: NAME -->`` markers), so no
figure on either page is ever typed in. Pages name the machine by its CPU model, core count and
library versions, and the command by its path in the repository: never a machine's own path.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
OVERVIEW = DOCS / "performance.md"


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; the platform's processor string elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _version(module: str) -> str:
    try:
        mod = __import__(module)
    except ImportError:
        return "not installed"
    return str(getattr(mod, "__version__", "?"))


def machine_facts() -> dict[str, str]:
    """CPU model, cores, Python and the versions of the libraries the hot paths use, and the
    load average when the benchmark started (a shared machine measures less under load)."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return {
        "CPU": cpu_model(),
        "cores": str(os.cpu_count()),
        "Python": platform.python_version(),
        "NumPy": _version("numpy"),
        "numba": _version("numba"),
        "pymavlink": _version("pymavlink"),
        "load average at start": f"{load:.1f}",
    }


def machine_line(facts: dict[str, str]) -> str:
    """``Machine: CPU ..., cores 2, Python 3.11.7, ...`` for a page."""
    return "Machine: " + ", ".join(f"{k} {v}" for k, v in facts.items()) + "."


def _portable(arg: str) -> str:
    """``arg`` without a machine's own folders: a path inside the repository relative to its
    root, any other absolute path by its file name (``--json /tmp/x/raw.json`` -> ``raw.json``)."""
    opt, eq, value = arg.partition("=") if arg.startswith("--") else ("", "", arg)
    p = Path(value)
    if p.is_absolute():
        value = str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else p.name
    return f"{opt}{eq}{value}"


def command_line(script: str, argv: Sequence[str]) -> str:
    """The command as a reader types it from the repository root (no machine path)."""
    return shlex.join(["python", f"benchmarks/{script}", *(_portable(a) for a in argv)])


def page_head(title: str, script: str, command: str, facts: dict[str, str]) -> list[str]:
    """The first lines of a page: its title, the command that measured and wrote it (so that a
    reader can rerun it) and the machine it ran on (so that a figure is read with its machine)."""
    return [
        f"# {title}",
        "",
        f"Measured and written by `benchmarks/{script}`:",
        "",
        "```",
        command,
        "```",
        "",
        machine_line(facts),
        "",
    ]


def write_page(
    name: str,
    text: str,
    headlines: Sequence[tuple[str, str, str]],
    command: str,
    facts: dict[str, str],
) -> Path:
    """Write ``docs/performance-<name>.md`` and this benchmark's block of the overview.

    ``headlines``: ``(what, measured, target)`` rows for the overview (``target`` may be "-").
    Returns the page's path.
    """
    page = DOCS / f"performance-{name}.md"
    page.write_text(text.rstrip("\n") + "\n", encoding="utf-8")
    begin, end = f"<!-- bench: {name} -->", f"<!-- /bench: {name} -->"
    block = [
        begin,
        f"### {name} ([performance-{name}.md](performance-{name}.md))",
        "",
        f"`{command}`; {machine_line(facts)}",
        "",
        "| what | measured | target |",
        "|---|---|---|",
        *(f"| {w} | {m} | {t} |" for w, m, t in headlines),
        end,
    ]
    overview = OVERVIEW.read_text(encoding="utf-8")
    start, stop = overview.find(begin), overview.find(end)
    if start >= 0 and stop > start:
        overview = overview[:start] + "\n".join(block) + overview[stop + len(end) :]
    else:
        overview = overview.rstrip("\n") + "\n\n" + "\n".join(block) + "\n"
    OVERVIEW.write_text(overview, encoding="utf-8")
    print(f"wrote {page.relative_to(ROOT)} and its block of {OVERVIEW.relative_to(ROOT)}")
    return page


def publish(
    name: str,
    text: str,
    headlines: Sequence[tuple[str, str, str]],
    command: str,
    facts: dict[str, str],
    *,
    write: bool,
    json_path: str | None = None,
    raw: object = None,
) -> None:
    """The end of a benchmark run: ``raw`` (the measured numbers) to ``json_path`` if given,
    then the page written (``write``, see :func:`write_page`) or only printed (a trial run
    must not overwrite the published page)."""
    if json_path:
        Path(json_path).write_text(json.dumps(raw, indent=1))
    if write:
        print(write_page(name, text, headlines, command, facts))
    else:
        print(text)


def add_baseline_arguments(ap: argparse.ArgumentParser) -> None:
    """``--baseline REV`` (measure the package at REV too, side by side) and ``--json-out FILE``
    (what :func:`measure_at_revision` calls the benchmark with: the raw figures, no page)."""
    ap.add_argument(
        "--baseline",
        metavar="REV",
        help="also measure the package at git revision REV, in the same run (side by side)",
    )
    ap.add_argument("--json-out", metavar="FILE", help="write the raw figures to FILE and stop")


def measure_at_revision(rev: str, script: str, args: Sequence[str]) -> object:
    """Run ``script`` (this tree's benchmark file, so the very same measurement) against the
    package as it was at git revision ``rev``, on this machine, now; return the JSON it writes.

    The revision is checked out into a temporary detached worktree and put first on
    ``PYTHONPATH``; ``script`` is called with ``args`` plus ``--json-out FILE``. This is how a
    page shows a baseline measured side by side with the present figures in one run, instead of
    quoting a number from another machine or another day.
    """
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bench-baseline-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), rev],
            check=True,
        )
        try:
            return _run_json(script, args, tree, Path(tmp))
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False
            )


def measure_here(script: str, args: Sequence[str]) -> object:
    """:func:`measure_at_revision` of this tree as it is (in a process of its own, as the
    baseline's is): the twin of a baseline measurement when the two alternate."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="bench-here-") as tmp:
        return _run_json(script, args, ROOT, Path(tmp))


def _run_json(script: str, args: Sequence[str], tree: Path, tmp: Path) -> object:
    import subprocess

    out = tmp / "figures.json"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, str(ROOT / "benchmarks" / script), *args, "--json-out", str(out)]
    subprocess.run(cmd, check=True, env=env, cwd=tmp)
    return json.loads(out.read_text())


def revision_name(rev: str) -> str:
    """``387c622`` for a revision (its short hash), or ``rev`` itself when git cannot say."""
    import subprocess

    r = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", rev], capture_output=True, text=True
    )
    return r.stdout.strip() or rev


def argv() -> list[str]:
    """This process's arguments after the script name (to print the command on the page)."""
    return sys.argv[1:]
