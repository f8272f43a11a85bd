"""The package layout (issue 23): one-way dependencies down the pipeline, no import circles,
small modules, and every documented import still working.

The import graph is read from the source with :mod:`ast` (module-level and function-level
imports; ``if TYPE_CHECKING:`` imports are left out of the circle count but must still respect
the layer order), independently of what Python happens to have imported.
"""

from __future__ import annotations

import ast
import importlib
import json
import re
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {
    "secmarl": ROOT / "secmarl",
    "secmarl.envs": ROOT / "envs",
    "secmarl.verify": ROOT / "verify",
}

#: The pipeline, top to bottom: a module may import only from its own layer or the ones above.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("secmarl", "secmarl._moved", "secmarl.errors", "secmarl.util"),
    ("secmarl.geometry", "secmarl.ltl"),
    ("secmarl.scenario",),
    ("secmarl.abstraction",),
    ("secmarl.security",),
    ("secmarl.plan",),
    ("secmarl.trajectory", "secmarl.verify"),
    ("secmarl.plots",),
    ("secmarl.envs",),
    ("secmarl.rl",),
    ("secmarl.cli", "secmarl.__main__"),
)
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for pkg, folder in FOLDERS.items():
        for f in folder.rglob("*.py"):
            parts = list(f.relative_to(folder).with_suffix("").parts)
            if pkg == "secmarl" and parts and parts[0] in ("envs", "verify"):
                continue  # build artefacts of an old layout, not packages of this one
            name = ".".join([pkg, *parts])
            out[name.removesuffix(".__init__")] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, bool]]:
    """``(imported secmarl module, under TYPE_CHECKING)`` for every import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    typing_only: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t != name and not name.startswith(t + "."):
                found.append((t, id(node) in typing_only))
    return found


def _layer(module: str) -> int:
    best, depth = None, -1
    for i, names in enumerate(LAYERS):
        for prefix in names:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > depth:
                best, depth = i, len(prefix)
    assert best is not None, f"{module} is in no layer of LAYERS"
    return best


EDGES = {name: _imports(name, path) for name, path in MODULES.items()}


def test_no_import_circles() -> None:
    graph = nx.DiGraph()
    graph.add_nodes_from(MODULES)
    graph.add_edges_from((a, b) for a, deps in EDGES.items() for b, typing in deps if not typing)
    circles = [sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1]
    assert circles == []


def test_dependencies_point_down_the_pipeline() -> None:
    upward = sorted(
        f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
        for a, deps in EDGES.items()
        for b, _ in deps
        if _layer(b) > _layer(a)
    )
    assert upward == []


def test_no_module_over_600_lines() -> None:
    sources = list(MODULES.values()) + sorted((ROOT / "secmarl").rglob("*.cpp"))
    long = {
        str(f.relative_to(ROOT)): n
        for f in sources
        if (n := len(f.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}


def test_no_old_module_path_inside_the_package() -> None:
    from secmarl._moved import MOVED

    old = sorted(f"{a} imports {b}" for a, deps in EDGES.items() for b, _ in deps if b in MOVED)
    text_imports = []
    for name, path in MODULES.items():
        for line in path.read_text().splitlines():
            m = re.match(r"\s*(?:from|import) (secmarl\.\w+)", line)
            if m and m.group(1) in MOVED and name != "secmarl._moved":
                text_imports.append(f"{name}: {line.strip()}")
    assert old == [] and text_imports == []


# -- public imports ------------------------------------------------------------------------

_IMPORT = re.compile(r"^\s*(?:>>>\s*)?from (secmarl(?:\.\w+)*) import ([\w, ()]+?)\s*(?:#.*)?$")
_DOTTED = re.compile(r"`(secmarl(?:\.\w+)+)`")


def _documented() -> list[tuple[str, str]]:
    """``(module, name)`` for each import shown in README.md and docs/*.md code."""
    out = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for line in doc.read_text().splitlines():
            m = _IMPORT.match(line)
            if m:
                for name in m.group(2).strip("()").split(","):
                    if name.strip():
                        out.append((m.group(1), name.strip().split(" as ")[0]))
    return sorted(set(out))


def _documented_dotted() -> list[str]:
    """Every ```secmarl.x.y``` written in README.md and docs/*.md."""
    out = set()
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        out.update(_DOTTED.findall(doc.read_text()))
    return sorted(out)


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_readme_and_docs_show_real_imports() -> None:
    documented = _documented()
    assert ("secmarl.plan", "plan") in documented  # the parser reads the README's Python block
    missing = []
    for module, name in documented:
        try:
            getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as err:
            missing.append(f"from {module} import {name}: {err}")
    assert missing == []


def test_dotted_names_in_the_docs_exist() -> None:
    missing = []
    for dotted in _documented_dotted():
        try:
            _resolve(dotted)
        except (ImportError, AttributeError) as err:
            missing.append(f"{dotted}: {err!r}")
    assert missing == []


@pytest.mark.parametrize(
    "name", sorted(n for n in MODULES if not any(p.startswith("_") for p in n.split(".")[1:]))
)
def test_every_public_all_name_imports(name: str) -> None:
    module = importlib.import_module(name)
    missing = [n for n in getattr(module, "__all__", ()) if not hasattr(module, n)]
    assert missing == []


# The public modules and their __all__ before issue 23 (git show 5da5d3b), recorded once: the
# old paths must keep every name, as the same object as in the module that now holds it.
OLD_ALL = json.loads((ROOT / "tests" / "data" / "public_all_0.1.json").read_text())


@pytest.mark.parametrize("old", sorted(OLD_ALL))
def test_old_import_paths_keep_their_names(old: str) -> None:
    from secmarl._moved import MOVED

    module = importlib.import_module(old)
    holders = [importlib.import_module(t) for t in MOVED.get(old, ())]
    missing, other = [], []
    for name in OLD_ALL[old] or ():
        if not hasattr(module, name):
            missing.append(name)
        elif holders and not any(getattr(h, name, None) is getattr(module, name) for h in holders):
            other.append(name)
    assert missing == [] and other == []


def test_old_paths_are_the_new_objects() -> None:
    import secmarl.abstraction.wts
    import secmarl.plots.paths
    import secmarl.security.twin
    import secmarl.wts
    from secmarl.plot_paths import trajectories_figure
    from secmarl.product import is_type_b, product
    from secmarl.twin import secure_twin

    assert secmarl.wts.WTS is secmarl.abstraction.wts.WTS
    assert trajectories_figure is secmarl.plots.paths.trajectories_figure
    assert secure_twin is secmarl.security.twin.secure_twin
    assert is_type_b.__module__ == "secmarl.security.type_b"
    assert product.__module__ == "secmarl.plan.product"
    assert "type_b_wts" in secmarl.product.__all__ and "global_wts" in dir(secmarl.product)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        secmarl.wts.nonexistent  # noqa: B018
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("secmarl._fast")  # private paths were not kept


def test_benchmarks_and_tests_import_what_exists() -> None:
    """Every ``from secmarl... import name`` in benchmarks/ and tests/ names a real object (the
    benchmarks are not run by the suite, so a stale import would only show when someone does)."""
    missing = []
    for f in sorted([*(ROOT / "benchmarks").glob("*.py"), *(ROOT / "tests").glob("*.py")]):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("secmarl"):
                module = importlib.import_module(node.module)
                for alias in node.names:
                    if alias.name != "*" and not hasattr(module, alias.name):
                        try:
                            importlib.import_module(f"{node.module}.{alias.name}")
                        except ImportError:
                            missing.append(f"{f.name}: from {node.module} import {alias.name}")
    assert missing == []


def test_packages_load_their_names_on_use() -> None:
    """Importing a package (or a light module of it) does not pull in the heavy libraries of
    the stages that use them: the QP solver, scipy, matplotlib, PettingZoo, torch."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import secmarl.plan, secmarl.scenario, secmarl.abstraction.wts, secmarl.security,"
        " secmarl.geometry, secmarl.plots\n"
        "from secmarl.plan import plan\n"
        "heavy = ('piqp', 'scipy', 'matplotlib', 'pettingzoo', 'torch', 'gymnasium')\n"
        "print(sorted(m for m in heavy if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    from secmarl.abstraction import build_wts
    from secmarl.plan import PlanOptions, plan

    assert callable(build_wts) and callable(plan) and PlanOptions().algorithm == "fast"


def test_file_paths_in_the_docs_exist() -> None:
    """Every repository path written in README.md and docs/*.md (``secmarl/plan/astar.py``,
    ``envs/world.py``, ...) names a file that exists, so the module map cannot go stale."""
    path = re.compile(
        r"\b(?:secmarl|envs|verify|tests|benchmarks)/[\w./-]+\.(?:py|cpp|hpp|toml|json)"
    )
    missing = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        missing += [
            f"{doc.name}: {p}" for p in path.findall(doc.read_text()) if not (ROOT / p).exists()
        ]
    assert missing == []
