"""The README's examples work as written: every ``surface-finish`` command in its code blocks
names a subcommand and options that exist, with choices the parser takes, and its Python
example runs."""

import re
import shlex
from pathlib import Path

import pytest

from baselines.cli import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _blocks(language: str) -> list[str]:
    return [body for lang, body in FENCE.findall(README.read_text()) if lang == language]


def _commands() -> list[str]:
    """Each ``surface-finish ...`` command of the README's shell blocks, continuation lines
    joined, comments dropped."""
    commands = []
    for body in _blocks("bash") + _blocks(""):
        text = body.replace("\\\n", " ")
        for line in text.splitlines():
            line = line.split("  #")[0].strip().removeprefix("$ ")
            for part in line.split("&&"):
                words = part.split()
                if words and words[0].endswith("surface-finish"):
                    commands.append(" ".join(words))
    return commands


def _subparsers():
    parser = build_parser()
    return parser._subparsers._group_actions[0].choices  # argparse's own table


COMMANDS = _commands()


def test_the_readme_has_commands():
    assert len(COMMANDS) >= 6
    assert any(" train " in c for c in COMMANDS) and any(" plan " in c for c in COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_command_uses_options_the_cli_has(command):
    """Each ``--option`` the README shows is one of its subcommand's, and each choice list it
    shows (``{a,b}`` or a literal value after an option with choices) is among the parser's."""
    words = command.split()
    subcommand = words[1]
    sub = _subparsers()
    assert subcommand in sub, f"README: unknown subcommand in {command!r}"
    actions = {option: action for action in sub[subcommand]._actions
               for option in action.option_strings}
    tokens = shlex.split(re.sub(r"[\[\]]", " ", command))
    for i, token in enumerate(tokens):
        if not token.startswith("--"):
            continue
        option = token.split("=")[0]
        assert option in actions, f"README: {subcommand} has no option {option} ({command!r})"
        action = actions[option]
        if action.choices is None or i + 1 >= len(tokens):
            continue
        value = tokens[i + 1]
        shown = ([] if value.isupper() or value.startswith("--")
                 else re.split(r"[,|]", value.strip("{}")))  # {a,b} or a|b: each one
        for choice in shown:
            if ":" in choice:  # residual:DIR
                choice = choice.split(":")[0] + ":"
                assert any(str(c).startswith(choice) for c in action.choices) or \
                    action.choices is None, command
                continue
            assert choice in [str(c) for c in action.choices], \
                f"README: {option} {choice} is not a choice of {subcommand} ({command!r})"


def test_the_python_example_runs(tmp_path, monkeypatch):
    """The README's environment example, executed as written."""
    monkeypatch.chdir(tmp_path)
    blocks = [b for b in _blocks("python") if "gym.make(" in b]
    assert blocks
    exec(compile(blocks[0], "README.md", "exec"), {})
