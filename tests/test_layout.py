"""The house rules, checked on the source tree (static: nothing is imported or run).

- Imports go one way, down the data flow (task -> observation -> policy -> primitive, README "Layout"): a
  module imports from its own stage or a lower one, never from a higher one, and ``aer_tasks`` never imports
  ``aer``. Every import counts, also the ones inside functions.
- The product (``aer``, ``aer_tasks``) imports no study (``studies/``).
- The import graph has no cycle.
- No module is past about 400 lines; every script is a thin entry point; no script imports another; no
  test edits ``sys.path``.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("aer_tasks", "aer", "aer.vision", "aer.skills", "aer.episode", "aer.pushdata", "aer.learning", "aer.evaluation", "aer.benchmark")
"""Lowest first: ``aer`` is the top-level modules (config, geometry, seeds, rundir, preflight) every stage uses."""
MAX_MODULE_LINES = 420
MAX_SCRIPT_LINES = 45


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every module of ``aer`` and ``aer_tasks`` (the ``tasks/`` folder)."""
    files = {}
    for package, folder in (("aer", ROOT / "aer"), ("aer_tasks", ROOT / "tasks")):
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            name = ".".join((package, *parts))
            files[name.removesuffix(".__init__")] = path
    return files


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """The project modules ``path`` imports, anywhere in the file (``from a.b import c`` counts a.b.c when
    that is a module, else a.b)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{alias.name}" if f"{node.module}.{alias.name}" in known else node.module for alias in node.names]
        else:
            continue
        found.update(name for name in names if name in known)
    return found


def stage_of(module: str) -> int:
    """Index in STAGES of the deepest stage holding ``module``."""
    return max(i for i, stage in enumerate(STAGES) if module == stage or module.startswith(stage + "."))


def import_graph() -> dict[str, set[str]]:
    files = module_files()
    return {name: imported_modules(path, set(files)) - {name} for name, path in files.items()}


def test_imports_never_go_up_a_stage():
    upward = [
        f"{module} ({STAGES[stage_of(module)]}) imports {target} ({STAGES[stage_of(target)]})"
        for module, targets in import_graph().items()
        for target in sorted(targets)
        if stage_of(target) > stage_of(module) and not target.startswith(module + ".")  # a package may import its own modules
    ]
    assert not upward, "\n".join(upward)


def test_the_product_imports_no_study():
    files = module_files()
    reaching = sorted(
        name for name, path in files.items()
        for node in ast.walk(ast.parse(path.read_text()))
        if (isinstance(node, ast.Import) and any(a.name.split(".")[0] == "studies" for a in node.names))
        or (isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "studies")
    )
    assert not reaching, f"the product imports a study: {reaching}"


def test_every_package_of_the_tree_is_in_the_distribution():
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    tree = {name for name, path in module_files().items() if path.name == "__init__.py"}
    assert tree == listed, f"pyproject.toml's packages: missing {sorted(tree - listed)}, stale {sorted(listed - tree)}"


def test_import_graph_has_no_cycle():
    graph = import_graph()
    state: dict[str, str] = {}

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = "open"
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                return path + [node, target]
            if target not in state and (cycle := visit(target, path + [node])):
                return cycle
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node, [])):
            pytest.fail("import cycle: " + " -> ".join(cycle[cycle.index(cycle[-1]):]))


def test_no_module_is_past_about_400_lines():
    long = {name: n for name, path in module_files().items() if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, f"split these modules (one idea each): {long}"


def test_scripts_are_thin_entry_points_that_import_no_other_script():
    for path in sorted((ROOT / "scripts").glob("*.py")):
        lines = len(path.read_text().splitlines())
        assert lines <= MAX_SCRIPT_LINES, f"{path.name} has {lines} lines: move its logic into aer/"
        tree = ast.parse(path.read_text())
        imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        others = {p.stem for p in (ROOT / "scripts").glob("*.py")} | {"scripts"}
        assert not imported & others, f"{path.name} imports another script: {imported & others}"


def test_no_test_edits_sys_path():
    for path in sorted((ROOT / "tests").rglob("*.py")):
        if path == Path(__file__).resolve():
            continue
        assert "sys.path" not in path.read_text(), f"{path.relative_to(ROOT)} edits sys.path: import from the installed package instead"


def test_the_files_scheduled_first_exist():
    from tests.conftest import SLOWEST_FILES

    assert [path for path in SLOWEST_FILES if not (ROOT / path).is_file()] == []  # a moved file would silently lose its place
