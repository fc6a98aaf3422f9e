"""The layout holds: no import circle in ``hierplan/``, every import points down the layers of
``docs/architecture.md``, no file over 700 lines, no private name imported from outside its
package, and the public API is there.

Imports are read from the source with :mod:`ast`: module-level ones, those inside functions and
those under ``if TYPE_CHECKING:`` alike (a circle of annotations is a circle of concepts too).
``from hierplan.a import b`` is an edge to ``hierplan.a.b`` when that is a module, else to
``hierplan.a``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "hierplan"
MAX_LINES = 700
LONG_FILE = 600  # a file longer than this says at its top why it is one piece

# The layers, lowest first: a module may import modules of its own layer (no circles) and of
# the layers below it, never of a layer above. Matched by the longest prefix.
LAYERS: list[tuple[str, ...]] = [
    (
        "hierplan.geometry",
        "hierplan.io",
        "hierplan.bounded_yaml",
        "hierplan.arg_types",
        "hierplan.heap",
    ),
    ("hierplan.contacts", "hierplan.collision"),
    ("hierplan.motion",),
    ("hierplan.scenario", "hierplan.scenario_types"),
    ("hierplan.contact_detection", "hierplan.plan_file", "hierplan.quality"),
    ("hierplan.programs",),
    ("hierplan.problem",),
    ("hierplan.planners",),
    (
        "hierplan.validate_plan",
        "hierplan.execution",
        "hierplan.viz",
        "hierplan.terminal",
        "hierplan.family",
    ),
    ("hierplan.api", "hierplan"),
    (
        "hierplan.cli",
        "hierplan.plan_cli",
        "hierplan.bench",
        "hierplan.sweep",
        "hierplan.__main__",
    ),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(name: str, path: Path) -> list[tuple[str, str]]:
    """``(target module, imported name)`` for every hierplan import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module == "hierplan" or module.startswith("hierplan."):
                for alias in node.names:
                    sub = f"{module}.{alias.name}"
                    out.append((sub, "") if sub in MODULES else (module, alias.name))
        elif isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names if a.name.startswith("hierplan")]
    return out


def import_graph() -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_nodes_from(MODULES)
    for name, path in MODULES.items():
        for target, _ in imports_of(name, path):
            if target != name:
                G.add_edge(name, target)
    return G


def layer_of(module: str) -> int:
    best, layer = -1, None
    for i, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, layer = len(prefix), i
    assert layer is not None, f"{module} is in no layer of tests/test_architecture.py"
    return layer


def test_the_graph_reads_imports_inside_functions_and_type_checking_blocks():
    G = import_graph()
    assert G.has_edge("hierplan.planners.entry", "hierplan.planners.combined")  # in a function
    assert G.has_edge("hierplan.contact_detection", "hierplan.scenario")  # TYPE_CHECKING
    assert G.number_of_nodes() == len(MODULES) >= 60


def test_no_import_circle():
    G = import_graph()
    cycles = list(nx.simple_cycles(G, length_bound=8))
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles[:5])
    assert nx.is_directed_acyclic_graph(G)


def test_imports_point_down_the_layers():
    up = [
        f"{a} (layer {layer_of(a)}) imports {b} (layer {layer_of(b)})"
        for a, b in import_graph().edges
        if layer_of(b) > layer_of(a)
    ]
    assert not up, "\n".join(up)


def test_a_circle_is_found_when_there_is_one():
    G = import_graph()
    G.add_edge("hierplan.geometry", "hierplan.problem")
    assert not nx.is_directed_acyclic_graph(G)
    assert layer_of("hierplan.problem") > layer_of("hierplan.geometry")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_file_length(module):
    path = MODULES[module]
    lines = path.read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"{path.relative_to(REPO)} has {lines} lines"
    if lines > LONG_FILE:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        assert "one piece" in doc, f"{path.relative_to(REPO)}: {lines} lines and no reason why"


def test_no_private_name_is_imported_from_outside_its_package():
    found = []
    roots = [PACKAGE, REPO / "tests", REPO / "examples", REPO / "benchmarks"]
    for root in roots:
        for path in root.rglob("*.py"):
            name = module_name(path) if root == PACKAGE else f"<{path.relative_to(REPO)}>"
            for target, imported in imports_of(name, path):
                if not imported.startswith("_") or imported.startswith("__"):
                    continue
                home = (
                    target
                    if MODULES.get(target, Path()).name == "__init__.py"
                    else (target.rpartition(".")[0])
                )
                if not name.startswith(home + "."):
                    found.append(f"{path.relative_to(REPO)} imports {target}.{imported}")
    assert not found, "\n".join(found)


def test_the_public_api():
    import hierplan

    for name in hierplan.__all__:
        value = getattr(hierplan, name)
        assert value.__doc__, f"hierplan.{name} has no docstring"
    assert {"load_scenario", "plan", "check", "simulate", "read_plan", "write_plan"} <= set(
        hierplan.__all__
    )
    assert set(hierplan.__all__) <= set(dir(hierplan))
    with pytest.raises(AttributeError):
        hierplan.no_such_name  # noqa: B018


def test_importing_hierplan_loads_neither_drake_nor_the_planners():
    code = (
        "import sys, hierplan; "
        "print(sorted(m for m in sys.modules if m.startswith(('pydrake', 'hierplan.'))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO
    ).stdout
    assert out.strip() == "[]"


def test_the_examples_use_only_the_public_api():
    for path in (REPO / "examples").glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hierplan"):
                pytest.fail(f"{path.name}: from {node.module} import ...")
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names if a.name.startswith("hierplan")]
                assert names in ([], ["hierplan"]), f"{path.name}: import {names}"
