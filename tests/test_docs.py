"""The documentation agrees with the code: its links resolve inside the project, every
default it quotes as ``name`` (value) is the value of that field in its one home, and every
figure the README's results quote is on the docs page it links to."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest

from surface_finish_env.config import EnvConfig

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
QUOTED_DEFAULT = re.compile(r"`(\w+)` \((-?[0-9][0-9.e+-]*)( mm| m| N| s| ms| Hz| N/m)?\)")
TO_SI = {None: 1.0, " m": 1.0, " N": 1.0, " s": 1.0, " Hz": 1.0, " N/m": 1.0,
         " mm": 1e-3, " ms": 1e-3}


def _env_defaults() -> dict[str, object]:
    config = EnvConfig()
    return {f.name: getattr(getattr(config, group.name), f.name)
            for group in fields(config) for f in fields(getattr(config, group.name))}


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_links_resolve_inside_the_project(document):
    missing = []
    for target in LINK.findall(document.read_text()):
        if "://" in target or target.startswith("mailto:"):
            continue
        resolved = (document.parent / target).resolve()
        if not resolved.exists() or ROOT not in (resolved, *resolved.parents):
            missing.append(target)
    assert missing == []


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_quoted_env_defaults_are_the_configs(document):
    defaults = _env_defaults()
    wrong = []
    for name, value, unit in QUOTED_DEFAULT.findall(document.read_text()):
        if name not in defaults:
            continue
        quoted = float(value) * TO_SI[unit or None]
        if quoted != pytest.approx(float(defaults[name]), rel=1e-9):
            wrong.append(f"{name}: quoted {value}{unit}, default {defaults[name]}")
    assert wrong == []


def test_the_default_check_sees_a_wrong_value(tmp_path, monkeypatch):
    """Not vacuous: the README quotes defaults this test reads, and a changed one fails."""
    text = (ROOT / "README.md").read_text()
    assert QUOTED_DEFAULT.search(text) and "`completion_contact_fraction` (0.8)" in text
    fake = tmp_path / "README.md"
    fake.write_text(text.replace("`completion_contact_fraction` (0.8)",
                                 "`completion_contact_fraction` (0.9)"))
    with pytest.raises(AssertionError):
        test_quoted_env_defaults_are_the_configs(fake)


README = ROOT / "README.md"
RESULT_LINE = re.compile(r"^- \*\*(?P<name>[^*]+)\*\*: (?P<text>.*)$", re.M)
PAGE_LINK = re.compile(r"\]\((docs/[\w.-]+\.md)\)")
FIGURE = re.compile(r"(?<![\w.])\d+(?:\.\d+)?")  # a figure, not the 10 of "UR10"


def _result_lines(text: str) -> list[tuple[str, str]]:
    """(name, text) of each bullet of the README's "## Current results" section."""
    section = text.split("## Current results", 1)[1].split("\n## ", 1)[0]
    return [(m["name"], m["text"]) for m in RESULT_LINE.finditer(section)]


def _unquoted_figures(text: str) -> list[str]:
    """Each README result line's figures that its linked docs page does not hold."""
    wrong = []
    for name, line in _result_lines(text):
        links = PAGE_LINK.findall(line)
        if not links:
            wrong.append(f"{name}: no link to the docs page that holds its figures")
            continue
        page = "\n".join((ROOT / link).read_text() for link in links)
        for figure in FIGURE.findall(line.split("](")[0]):
            if not re.search(rf"(?<![\d.]){re.escape(figure)}(?![\d])", page):
                wrong.append(f"{name}: {figure} is not on {', '.join(links)}")
    return wrong


def test_readme_results_are_the_docs_figures():
    """Every figure a README result line quotes stands on the docs page it links to, so the
    README cannot drift from the dated tables (docs/planner.md, docs/finishing.md, ...)."""
    text = README.read_text()
    lines = _result_lines(text)
    assert len(lines) >= 6
    assert all(FIGURE.search(line) for _, line in lines), "a result line without a figure"
    assert _unquoted_figures(text) == []


def test_the_result_check_sees_a_wrong_figure():
    """Not vacuous: a result line with a figure its page does not hold, or without its link,
    fails."""
    text = README.read_text()
    assert "0.2508 m/s" in text.split("## Current results", 1)[1]
    assert _unquoted_figures(text.replace("0.2508 m/s", "0.2608 m/s"))
    assert "in 64.8 s" in text
    assert _unquoted_figures(text.replace("in 64.8 s", "in 65.9 s"))
    unlinked = re.sub(r" \(\[docs/planner\.md\]\(docs/planner\.md\)\)", "", text, count=1)
    assert any("no link" in w for w in _unquoted_figures(unlinked))
