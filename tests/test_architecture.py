"""The layering the project promises: planners → surface_finish_env → baselines, one way, and
no import cycle inside a package (every import counted, local ones included)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planners", "surface_finish_env", "baselines")
FORBIDDEN = {"planners": ("surface_finish_env", "baselines"), "surface_finish_env": ("baselines",)}


def module_imports() -> dict[str, set[str]]:
    """Project module name -> the project modules it imports (anywhere in its body)."""
    graph: dict[str, set[str]] = {}
    for package in PACKAGES:
        for file in (ROOT / package).rglob("*.py"):
            parts = file.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            targets = set()
            for node in ast.walk(ast.parse(file.read_text(), str(file))):
                if isinstance(node, ast.Import):
                    targets |= {alias.name for alias in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    targets.add(node.module)
                    targets |= {f"{node.module}.{alias.name}" for alias in node.names}
            graph[name] = {t for t in targets if t.split(".")[0] in PACKAGES}
    # keep only targets that are modules (from x import name: name may be a function)
    return {m: {t for t in ts if t in graph and t != m} for m, ts in graph.items()}


def test_layers_import_one_way():
    bad = [(m, t) for m, targets in module_imports().items() for t in targets
           if t.split(".")[0] in FORBIDDEN.get(m.split(".")[0], ())]
    assert bad == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle_inside_a_package(package):
    graph = {m: {t for t in ts if t.split(".")[0] == package
                 and not (m.startswith(t + ".") and t.count(".") < m.count("."))}
             for m, ts in module_imports().items() if m.split(".")[0] == package}
    # a package's __init__ importing its submodules is not a cycle of the submodules
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, stack: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycle.extend(stack[stack.index(nxt):] + [node, nxt] if nxt in stack
                             else [node, nxt])
                return True
            if state.get(nxt) is None and visit(nxt, [*stack, node]):
                return True
        state[node] = 2
        return False

    for module in sorted(graph):
        if state.get(module) is None and visit(module, []):
            break
    assert cycle == []


def test_the_check_sees_a_cycle(monkeypatch, tmp_path):
    """The cycle search is not vacuous: a two-module cycle is reported."""
    graph = {"baselines.a": {"baselines.b"}, "baselines.b": {"baselines.a"}}
    monkeypatch.setattr(__import__(__name__), "module_imports", lambda: graph)
    with pytest.raises(AssertionError):
        test_no_import_cycle_inside_a_package("baselines")


def _project_files() -> list[Path]:
    """The repository's files: tracked, or new and not ignored (virtualenvs, caches and
    build outputs are ignored, whatever their names); without git, a walk that skips them."""
    import subprocess

    try:
        listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                                cwd=ROOT, capture_output=True, text=True, check=True).stdout
        return [ROOT / line for line in listed.splitlines() if (ROOT / line).is_file()]
    except (OSError, subprocess.CalledProcessError):
        return [f for f in ROOT.rglob("*") if f.is_file() and not any(
            p.startswith((".git", ".venv")) or p in ("__pycache__", "node_modules")
            or p.endswith(".egg-info") for p in f.relative_to(ROOT).parts)]


def test_no_file_cites_a_file_outside_the_project():
    """The project is self-contained: nothing refers to the shared reference folder or to
    documents that are not in the repository."""
    outside = ("EQUATIONS.md", "DEVELOPERS.md", "../shared", "/shared/")
    offenders = []
    for file in _project_files():
        if file.suffix not in (".py", ".md", ".toml", ".txt", ".cfg", ".yml", ".yaml", "") \
                or file == Path(__file__).resolve():
            continue
        text = file.read_text(errors="ignore")
        offenders += [f"{file.relative_to(ROOT)}: {o}" for o in outside if o in text]
    assert offenders == []
