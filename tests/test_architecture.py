"""The layout's promises, checked on the source: which folder imports which, the core never imports a plugin,
the built-in plugins use only the public API, the data tools need no torch, and 0.1 import paths still work."""

import ast
import re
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
    "live": {"errors", "stream"},  # the robot's side too: numpy, pylsl and the streaming predictor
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


def test_api_names_resolve_and_data_tools_need_no_torch():
    code = ("import sys, exotask.api as a; [getattr(a, n) for n in a.__all__ if n not in ('Task', 'TaskLabels', "
            "'mlp_head', 'output_layer', 'contract_violations', 'CircularRMSE', 'circular_rmse', 'circular_difference', 'BalancedAccuracy',"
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
    """contrib/exotask-har and contrib/exotask-baselines are found through their entry points only: no core module
    imports them or names the activity task."""
    for path in MODULES:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert not any(n.startswith(("exotask_har", "exotask_baselines")) for n in names), \
                    f"{path.name}:{node.lineno} imports a contrib package"
            if isinstance(node, ast.Constant) and node.value == "activity":
                raise AssertionError(f"{path.relative_to(ROOT)}:{node.lineno}: the core special-cases 'activity'")


def _public_functions(path: Path):
    """(name, parameters) of every public function of a module and public method of its public classes
    (``self``/``cls`` not counted); nested functions are the implementation's own."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and not item.name.startswith("_"):
                    yield f"{node.name}.{item.name}", item


def _parameters(fn: ast.FunctionDef) -> list[str]:
    args = fn.args
    names = [a.arg for a in (*args.posonlyargs, *args.args, *args.kwonlyargs)]
    if args.vararg:
        names.append("*" + args.vararg.arg)
    if args.kwarg:
        names.append("**" + args.kwarg.arg)
    return [n for n in names if n not in ("self", "cls")]


#: what a function of the workflow and experiment layers may take at most: a few names and settings objects
MAX_PARAMETERS = 6


def test_public_functions_of_the_upper_layers_take_settings_objects_not_long_signatures():
    long = []
    for path in sorted((PACKAGE / "workflows").rglob("*.py")) + sorted((PACKAGE / "experiments").rglob("*.py")):
        for name, fn in _public_functions(path):
            params = _parameters(fn)
            if len(params) > MAX_PARAMETERS:
                long.append(f"{path.relative_to(ROOT)}: {name}({', '.join(params)})")
    assert not long, "more than 6 parameters; group them in a settings object:\n" + "\n".join(long)


#: the names the built-in and contrib plugins register under (tasks and dataset readers): configuration, never
#: code, in the core. Label column names are data, not plugin names: a column key of a recording's labels is
#: allowed (``labels={"terrain": ...}``, ``rec.labels["terrain"]``).
PLUGIN_NAMES = ("gait_phase", "terrain", "activity", "hugadb", "csv")


def _label_column_constants(tree: ast.AST) -> set[int]:
    """ids of the string constants a module uses as label column keys of a recording."""
    ids: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "labels" and isinstance(node.value, ast.Dict):
            ids |= {id(k) for k in node.value.keys if isinstance(k, ast.Constant)}
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Attribute) and node.value.attr == "labels":
            if isinstance(node.slice, ast.Constant):
                ids.add(id(node.slice))
    return ids


def test_the_core_names_no_plugin():
    """No plugin name as a string literal anywhere in the core but the experiments layer (a study names the
    plugins it needs; the core takes them from configuration: experiment.task, report.group_by, --option ...)."""
    found = []
    for path in MODULES:
        if _part(path) == "experiments":
            continue
        tree = ast.parse(path.read_text())
        allowed = _label_column_constants(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value in PLUGIN_NAMES and id(node) not in allowed:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: names plugin-specific '{node.value}'")
    assert not found, "\n".join(found)


def _private_imports(path: Path) -> list[str]:
    """The ``_private`` names of another module that ``path`` imports (``from exotask.x import _name``); a package
    importing its own private module (``from . import _compat``) is its own business."""
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or not (node.level or (node.module or "").startswith("exotask")):
            continue
        for alias in node.names:
            if alias.name.startswith("_") and not alias.name.startswith("__") and not (node.level and not node.module):
                out.append(f"{path.relative_to(ROOT)}:{node.lineno}: {alias.name} from {node.module or '.'}")
    return out


def _private_attributes(path: Path) -> list[str]:
    """``obj._name`` reads of another object's private members (not ``self``'s or ``cls``'s)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in {"self", "cls"})):
            out.append(f"{path.relative_to(ROOT)}:{node.lineno}: .{node.attr}")
    return out


def test_no_module_bench_or_test_imports_another_modules_private_names():
    outside = [*sorted((ROOT / "bench").glob("*.py")), *sorted((ROOT / "tests").rglob("*.py")),
               *sorted((ROOT / "plugins").rglob("*.py")), *sorted((ROOT / "contrib").rglob("*.py"))]
    found = [line for p in [*MODULES, *outside] if "fixtures" not in p.parts for line in _private_imports(p)]
    # benches, tests and plugins use what a user can: no private member of exotask's objects either
    found += [line for p in outside if "fixtures" not in p.parts and p.name != "test_architecture.py"
              for line in _private_attributes(p)]
    assert not found, "\n".join(found)


def documented_imports() -> dict[str, set[str] | None]:
    """The last column of the table in docs/architecture.md: part → the parts it may import (None: anything)."""
    doc = (ROOT / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^\| `([\w.]+?)(?:\.py|/)` \| .* \| ([^|]+) \|$", doc, re.M)
    out: dict[str, set[str] | None] = {}
    for part, column in rows:
        column = re.sub(r"\([^)]*\)", "", column).strip()  # notes in parentheses narrow a part, not the graph
        out[part] = None if column == "anything" else set() if column == "nothing" else {
            n.strip() for n in column.split(",")}
    return out


def test_the_map_in_the_docs_is_the_table_this_test_enforces():
    doc = documented_imports()
    assert set(doc) == set(ALLOWED), f"docs/architecture.md lists {sorted(doc)}; the package has {sorted(ALLOWED)}"
    for part, allowed in ALLOWED.items():
        mine = None if allowed is None else allowed - {part}
        assert doc[part] == mine, f"docs/architecture.md says {part} may import {doc[part]}; the test allows {mine}"
