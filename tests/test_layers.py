"""The house rules, checked on the source: layered imports, small modules, no outside citations.

The layers are listed in ``docs/design.md`` (section "Layers"). A module may import from a
lower layer or from its own unit (the same sub-package); anything else is an upward or
sideways import. Lazy imports inside functions count as imports.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "robustgait"

# Bottom to top. Each entry is a list of units; a unit is a module or a sub-package.
LAYERS: list[list[str]] = [
    ["robustgait", "robustgait.errors", "robustgait.files", "robustgait.jit"],
    ["robustgait.spec"],
    ["robustgait.model"],
    ["robustgait.control"],
    ["robustgait.sim"],
    ["robustgait.analysis"],
    ["robustgait.artifacts", "robustgait.assemble"],
    ["robustgait.plots"],
    ["robustgait.validation"],
    ["robustgait.learning"],
    ["robustgait.stages"],
    ["robustgait.pipeline"],
    ["robustgait.cli_common"],
    ["robustgait.cli_robot", "robustgait.cli_results"],
    ["robustgait.cli"],
    ["robustgait.__main__"],
]
# Layers that take arrays and parameter records: the GaitSpec is read above them.
NO_SPEC_UNITS = ("robustgait.model", "robustgait.control", "robustgait.sim", "robustgait.analysis")
MAX_LINES = 500
# What a user of the project cannot open: files outside the repository, or a tracker.
OUTSIDE_CITATION = re.compile(
    r"(?<!docs/)\b(?:DESIGN|STYLE)\.md|\.\./shared|(?i:\bbrief:|\bissues? \d+)"
)


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _unit(module: str) -> tuple[int, str]:
    """(layer index, unit) of a module: the longest unit that is a prefix of its name."""
    best: tuple[int, str] | None = None
    for i, units in enumerate(LAYERS):
        for u in units:
            if (module == u or module.startswith(u + ".")) and (
                best is None or len(u) > len(best[1])
            ):
                best = (i, u)
    assert best is not None, f"{module} is in no layer: add it to LAYERS and docs/design.md"
    return best


def _resolve(name: str) -> str:
    """The module a dotted import name refers to (``pkg.mod.attr`` -> ``pkg.mod``)."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def _imports(module: str, top_level_only: bool = False) -> set[str]:
    tree = ast.parse(MODULES[module].read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    out: set[str] = set()
    is_pkg = MODULES[module].name == "__init__.py"
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            names = [f"{prefix}.{a.name}" for a in node.names] + [prefix]
        else:
            continue
        for n in names:
            if n == "robustgait" or n.startswith("robustgait."):
                r = _resolve(n)
                if r in MODULES and r != module:
                    out.add(r)
    return out


def test_every_module_has_a_layer() -> None:
    for m in MODULES:
        _unit(m)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_run_down_the_layers(module: str) -> None:
    layer, unit = _unit(module)
    bad = []
    for target in sorted(_imports(module)):
        t_layer, t_unit = _unit(target)
        if t_unit == unit or t_layer < layer:
            continue
        if target == "robustgait" and module != "robustgait":
            continue  # the root package only holds __version__
        kind = "upward" if t_layer > layer else "sideways"
        bad.append(f"{target} ({kind})")
    assert not bad, f"{module} imports " + ", ".join(bad)


def test_no_import_cycle() -> None:
    graph = {m: _imports(m, top_level_only=True) for m in MODULES}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith(NO_SPEC_UNITS)))
def test_lower_layers_do_not_read_the_gait_spec(module: str) -> None:
    assert "robustgait.spec" not in _imports(module), (
        f"{module} imports robustgait.spec: take arrays and parameter records, and build them "
        "from the spec in the stage or trial layer"
    )


def test_modules_stay_small() -> None:
    big = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not big, f"modules over {MAX_LINES} lines: {big}"


def test_the_product_cites_only_its_own_documents() -> None:
    hits = []
    for p in MODULES.values():
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if OUTSIDE_CITATION.search(line):
                hits.append(f"{p.relative_to(PACKAGE.parent)}:{i}: {line.strip()}")
    readme = PACKAGE.parent / "README.md"
    for i, line in enumerate(readme.read_text().splitlines(), 1):
        if OUTSIDE_CITATION.search(line):
            hits.append(f"README.md:{i}: {line.strip()}")
    assert not hits, "cites a file outside the repository or a tracker:\n" + "\n".join(hits)
