"""The documentation agrees with the code: its links resolve inside the project, and every
default it quotes as ``name`` (value) is the value of that field in its one home."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest

from surface_finish_env.config import EnvConfig

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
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
