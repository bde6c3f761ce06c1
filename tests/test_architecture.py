"""The layout's promises, checked on the source: which folder imports which, the core never imports a plugin,
the built-in plugins use only the public API, the data tools need no torch, and 0.1 import paths still work."""

import ast
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "exotask"
LOWER = {"errors", "fileio"}
#: what each part of the package may import from exotask (besides the package root for __version__);
#: docs/architecture.md shows the same table
ALLOWED = {
    "errors": set(),
    "fileio": {"errors"},
    "_compat": set(),
    "__init__": {"_compat"},
    "recordings": LOWER | {"recordings"},
    "gait": LOWER | {"recordings", "gait"},
    "contracts": LOWER | {"recordings", "contracts"},
    "data": LOWER | {"recordings", "gait", "contracts", "data"},
    "model": LOWER | {"recordings", "gait", "contracts", "data", "model"},
    "config": LOWER | {"_compat", "recordings", "gait", "data", "model"},  # model: its torch-free specs only
    "deploy": LOWER | {"recordings", "gait", "contracts", "data", "model", "deploy"},
    "stream": {"errors", "deploy"},  # deploy.format always; deploy.export only when handed a checkpoint
    "workflows": LOWER | {"recordings", "gait", "contracts", "data", "model", "config", "workflows", "stream"},
    "experiments": LOWER | {"recordings", "gait", "contracts", "data", "model", "config", "workflows", "experiments"},
    "api": {"recordings", "gait", "contracts", "model", "errors"},
    "cli": None,  # the entry point may import anything
    "testing": {"cli"},  # runs the entry point in-process for tests (exotask's and plugins')
}


def _part(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, top-level exotask part) of every import of exotask in ``path``; relative imports resolved."""
    tree = ast.parse(path.read_text())
    pkg = path.relative_to(ROOT).with_suffix("").parts[:-1] if path.name != "__init__.py" else path.relative_to(ROOT).parts[:-1]
    if path.name != "__init__.py":
        pkg = path.relative_to(ROOT).parts[:-1]
    found = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(pkg[: len(pkg) - node.level + 1])
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] if node.module else [f"{mod}.{a.name}" for a in node.names]
            elif node.module:
                names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for n in names:
            parts = n.split(".")
            if parts[0] == "exotask_plugins":
                found.append((node.lineno, "exotask_plugins"))
            elif parts[0] == "exotask" and len(parts) > 1:
                found.append((node.lineno, parts[1]))
    return found


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_each_module_imports_only_the_layers_below_it(path):
    part = _part(path)
    allowed = ALLOWED.get(part, "unlisted")
    assert allowed != "unlisted", f"{part}: new part of the package; add it to ALLOWED and docs/architecture.md"
    for line, target in _imports(path):
        assert target != "exotask_plugins", f"{path.name}:{line}: the core never imports a plugin"
        if allowed is not None and target != "__init__":
            assert target in allowed | {"__version__"}, f"{path.relative_to(ROOT)}:{line}: {part} may not import {target}"


def test_the_parts_import_each_other_without_cycles():
    """The graph of which part imports which (every import, at the top of a module or inside a function) has no
    cycle: each part can be read, tested and changed knowing only the parts below it."""
    graph: dict[str, set[str]] = {}
    for path in MODULES:
        part = _part(path)
        graph.setdefault(part, set()).update(t for _, t in _imports(path) if t not in (part, "__init__", "__version__"))
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                pytest.fail("import cycle: " + " -> ".join(trail[trail.index(nxt):] + [nxt]))
            if not state.get(nxt):
                visit(nxt, trail + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if not state.get(node):
            visit(node, [node])


def test_builtin_plugins_import_only_the_public_api():
    for path in (ROOT / "plugins").rglob("*.py"):
        for line, target in _imports(path):
            assert target == "api", f"{path.relative_to(ROOT)}:{line} imports exotask.{target}; plugins use exotask.api"


def test_the_core_names_no_plugin():
    """No plugin name as a string literal in the workflow layers (experiments declare theirs as constants/config)."""
    for path in list((PACKAGE / "workflows").rglob("*.py")) + [PACKAGE / "cli.py"]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in ("gait_phase", "terrain", "activity", "hugadb"):
                pytest.fail(f"{path.relative_to(ROOT)}:{node.lineno}: names plugin-specific '{node.value}'")


def test_api_names_resolve_and_data_tools_need_no_torch():
    code = ("import sys, exotask.api as a; [getattr(a, n) for n in a.__all__ if n not in ('Task', 'TaskLabels', "
            "'mlp_head', 'contract_violations', 'CircularRMSE', 'circular_rmse', 'circular_difference', 'BalancedAccuracy',"
            " 'LossWeighting', 'weighting_violations', 'ClassificationTask')];"
            " import exotask.workflows.inspect, exotask.config, exotask_plugins.datasets.hugadb, exotask_plugins.datasets.csv;"
            " assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
    import exotask.api as api

    assert {n for n in api.__all__ if getattr(api, n) is None} == set()
    with pytest.raises(AttributeError, match="the plugin API is"):
        api.NotThere  # noqa: B018


def test_old_import_paths_warn_and_give_the_same_objects():
    from exotask._compat import MOVED, ExotaskDeprecationWarning

    code = ("import warnings; warnings.simplefilter('error');\n"
            "try:\n import exotask.task\nexcept DeprecationWarning as w: print(w)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "exotask.task moved to exotask.contracts.task" in out and "exotask.api" in out
    import importlib

    for old, new in MOVED.items():
        sys.modules.pop(old, None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            mod = importlib.import_module(old)
        assert any(issubclass(w.category, ExotaskDeprecationWarning) for w in caught), old
        real = importlib.import_module(new)
        public = [k for k in vars(real) if not k.startswith("_")]
        assert public and all(getattr(mod, k) is getattr(real, k) for k in public), old
    from exotask.api import Task
    from exotask.task import Task as OldTask  # noqa: F401  (the docs of 0.1 used this path)

    assert OldTask is Task


def test_every_package_folder_is_shipped_in_the_wheel():
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in PACKAGE.rglob("__init__.py")}
    found |= {"exotask_plugins" + "".join("." + q for q in p.parent.relative_to(ROOT / "plugins").parts)
              for p in (ROOT / "plugins").rglob("__init__.py")}
    assert found <= listed, f"missing from pyproject's packages: {sorted(found - listed)}"


def test_the_core_knows_no_third_party_task():
    """contrib/exotask-har is found through its entry point only: no core module imports it or names its task."""
    for path in MODULES:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert not any(n.startswith("exotask_har") for n in names), f"{path.name}:{node.lineno} imports exotask_har"
            if isinstance(node, ast.Constant) and node.value == "activity":
                raise AssertionError(f"{path.relative_to(ROOT)}:{node.lineno}: the core special-cases 'activity'")
