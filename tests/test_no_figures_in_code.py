"""No measured figures in the package code: the comments and docstrings of ``planners/``,
``surface_finish_env/`` and ``baselines/`` give reasons, not measurements.

A measured figure (a wall time, an iteration count, one result "against" another, "3× faster",
"(measured: 9.2 s)") goes stale as the code changes, and a docstring cannot carry the date,
commit and command that produced it. Those live on the docs pages (docs/planner.md,
docs/finishing.md, docs/residual.md, ...); the code points there ("measured: docs/planner.md,
``bench_planner.py``"). Physical constants and definitions with units ("10 N", "1 mm tube",
"125 Hz", "5 rad/s²", "a 0.3 s time constant") are not measurements and pass.

Comments are read with ``tokenize`` and docstrings with ``ast``, so code (``max_iterations=400``,
f-strings that print iterations) is never scanned.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planners", "surface_finish_env", "baselines")
# Known exceptions (files being written elsewhere), scanned again once they are finished:
KNOWN_EXCEPTIONS: tuple[str, ...] = ()

_NUM = r"[-−+~≈]?\d+(?:[.,]\d+)?(?:\s*[-–]\s*\d+(?:\.\d+)?)?"
_TIME = r"(?:s|ms|min|µs|us|h)\b"
# Each pattern is the shape of a measurement, not of a quantity: a bare "10 N" or "0.3 s"
# matches none of them.
MEASURED_FIGURE = {
    # one result against another: "8.9 s against 10.2 s", "58 against 67", "0.22 mm against 0.43"
    # (a few words may come between: "1.67 N on the optimizer's path against 0.25 N")
    "against": re.compile(
        rf"{_NUM}(?:\s*%|\s*[^\s\d]+)?(?:\s+[^\s\d]+){{0,5}}?\s+against\s+{_NUM}"),
    "against (figure after)": re.compile(rf"\bagainst\s+{_NUM}\s*(?:%|{_TIME}|iterations)"),
    # iteration counts: "71 iterations", "in 2-3 iterations", "1919 iterations in all"
    "iteration count": re.compile(rf"\b{_NUM}\s+(?:IPOPT\s+)?iterations\b"),
    # "× faster", "x slower", "4-6x the solve time", "2x the solve time"
    "times faster": re.compile(
        rf"{_NUM}\s*[×x]\s+(?:faster|slower|the\s+(?:solve|wall)|more|less)"),
    "percent faster": re.compile(rf"{_NUM}\s*%\s+(?:faster|slower)"),
    # "(measured: 9.2 s)", "measured ... 41.4 s"
    "measured with a figure": re.compile(
        rf"\bmeasured\b[^.;)]{{0,60}}?{_NUM}\s*(?:%|{_TIME}|iterations)"),
    "figure, measured": re.compile(rf"{_NUM}\s*(?:{_TIME}|iterations)[^.;(]{{0,60}}\(measured\)"),
    # wall time of a run: "takes 41.4 s", "solve 5.5 s", "CPU 5.5 s", "costs ~8 µs"
    "wall time": re.compile(
        rf"\b(?:takes?|took|solves?|wall|CPU|compil\w*|plans? in|saves?|costs?)\s+"
        rf"(?:about\s+|only\s+)?{_NUM}\s*{_TIME}"),
    "time, wall": re.compile(rf"{_NUM}\s*{_TIME}\s+(?:CPU|wall|of (?:the )?(?:~\d+ s )?solve)"),
    # a metric's measured value: "force RMSE 0.25 N", "-28 % force RMSE", "CoV 0.22"
    "metric value": re.compile(rf"(?:\bRMSE|\bCoV)\b[^.;\d\[(]{{0,25}}?{_NUM}"),
    "metric change": re.compile(rf"{_NUM}\s*(?:%|N|mm)\s+(?:\w+\s+)?(?:RMSE|CoV)\b"),
}


def measured_figures(text: str) -> list[str]:
    """The measured-figure patterns ``text`` matches, as 'name: matched text'."""
    flat = " ".join(text.split())  # a figure split over two comment lines is still one
    return [f"{name}: {m.group(0)!r}" for name, pattern in MEASURED_FIGURE.items()
            for m in pattern.finditer(flat)]


def comments_and_docstrings(source: str) -> list[tuple[int, str]]:
    """(line, text) of every comment block (consecutive comment lines joined) and docstring."""
    found: list[tuple[int, str]] = []
    block: list[str] = []
    start = last = 0
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            line = tok.start[0]
            if block and line != last + 1:
                found.append((start, " ".join(block)))
                block = []
            if not block:
                start = line
            block.append(tok.string.lstrip("#").strip())
            last = line
    if block:
        found.append((start, " ".join(block)))
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=True)
            if doc:
                found.append((node.body[0].lineno, doc))
        # attribute docstrings: a string statement right after an assignment
        if isinstance(node, (ast.Module, ast.ClassDef)):
            for prev, stmt in zip(node.body, node.body[1:], strict=False):
                if (isinstance(prev, (ast.Assign, ast.AnnAssign))
                        and isinstance(stmt, ast.Expr)
                        and isinstance(stmt.value, ast.Constant)
                        and isinstance(stmt.value.value, str)):
                    found.append((stmt.lineno, stmt.value.value))
    return found


def offences(path: Path) -> list[str]:
    rel = path.relative_to(ROOT).as_posix()
    return [f"{rel}:{line}: {hit}"
            for line, text in comments_and_docstrings(path.read_text())
            for hit in measured_figures(text)]


def package_files() -> list[Path]:
    files = sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))
    return [p for p in files
            if not any(p.relative_to(ROOT).as_posix().startswith(e) for e in KNOWN_EXCEPTIONS)]


def test_the_scan_reads_the_packages():
    """Not vacuous: it finds the package files, and their comments and docstrings."""
    files = package_files()
    assert len(files) > 50
    assert any(p.name == "collocation.py" for p in files)
    texts = comments_and_docstrings((ROOT / "planners" / "trajectory" / "collocation.py")
                                    .read_text())
    assert len(texts) > 20


def test_no_measured_figures_in_package_comments_or_docstrings():
    found = [o for p in package_files() for o in offences(p)]
    assert found == [], ("measured figures in the package code; move them to the docs page "
                         "that holds the figures (with date, commit and command) and point "
                         "there:\n" + "\n".join(found))


@pytest.mark.parametrize("text", [
    "The rows cost ~2x the solve time on the UR10 blade (7.6 s against 3.4 s).",
    "UR10 44 waypoints 9.2 s against 10.2 s, the same iterations",
    "adaptive: fewer iterations than monotone (measured: 58 against 67 on the UR10)",
    "The whole program took 41.4 s.",
    "the 128-waypoint raster's free solves: 1222 iterations",
    "a raster piece 3.1× faster than before",
    "it is 2x faster",
    "(measured: 5.5 s)",
    "Planned blade task: lateral RMSE 0.22 mm against 0.43.",
    "-28 % force RMSE at 0.1 s and gamma 0.98",
    "The bound costs 4-6x the solve time.",
    "Converges in 2-3 iterations when the hint is one control step old.",
    "the removal map's CoV 0.22 with them",
    "force RMSE on the passes: 1.67 N on the optimizer's path against 0.25 N",
    "IPOPT takes 288 iterations (midpoints)",
    "UR10 weave, 100 waypoints: 32.5 s CPU automatic",
    "``np.cross`` costs ~10 µs per call",
])
def test_the_scan_sees_a_measured_figure(text):
    """Each of these is a measurement, and the scan names it."""
    assert measured_figures(text), text


@pytest.mark.parametrize("text", [
    "Press with 10 N along the tool axis; the tool is kept within a 1 mm tube.",
    "Control at 125 Hz, physics at 1 ms: 8 substeps per env step.",
    "Acceleration limits default to 5 rad/s² (joints 1-3) and 10 rad/s² (4-6).",
    "The force offset passes a 0.3 s low-pass; the horizon is 100 steps = 0.8 s at 125 Hz.",
    "max_iterations: IPOPT iteration limit.",
    "The pad is on a slide of 4000 N/m (2.5 mm at 10 N).",
    "Measured figures: docs/planner.md, ``bench_planner.py``.",
    "the measured contact normal force f_c [N], positive when pressing",
    "Fewer iterations than monotone on both blade tasks (measured: docs/planner.md).",
])
def test_the_scan_passes_definitions(text):
    """Constants and definitions with units, and pointers to the docs, are not measurements."""
    assert measured_figures(text) == [], text


def test_the_scan_reads_comments_and_docstrings_not_code(tmp_path):
    """A figure in a comment or a docstring fails; the same text in code does not."""
    source = (
        '"""Module docstring: plans in 41.4 s."""\n'
        'def f():\n'
        '    """Solves in 58 iterations."""\n'
        '    x = "took 41.4 s"  # 9.2 s against 10.2 s\n'
        '    # the same plan, 3x faster\n'
        '    return x\n'
        'LIMIT = 3\n'
        '"""Attribute docstring: 71 iterations against 296."""\n'
    )
    found = [hit for _, text in comments_and_docstrings(source) for hit in measured_figures(text)]
    assert len(found) >= 5
    assert not any("took 41.4 s" in hit for hit in found)
    bad = tmp_path / "bad.py"
    bad.write_text(source)
    assert measured_figures(bad.read_text())  # the raw text also has them
