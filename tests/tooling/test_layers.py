"""The layer rule of docs/ARCHITECTURE.md, enforced: every import in src (module-level,
function-level and TYPE_CHECKING ones alike: the source is walked, nothing is imported) goes to
the importer's own layer or one below it, and no module imports itself back through others.

The layer table is read from ARCHITECTURE.md, so the document and the test cannot drift apart.
"""

from __future__ import annotations

import ast
import itertools
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
ARCHITECTURE = ROOT / "docs" / "ARCHITECTURE.md"


def _modules() -> dict[str, Path]:
    """Every module of ours: dotted name -> file."""
    mods: dict[str, Path] = {}
    for pkg in sorted(SRC.iterdir()):
        if not (pkg / pkg.name / "__init__.py").is_file():
            continue
        for f in sorted((pkg / pkg.name).rglob("*.py")):
            parts = list(f.relative_to(pkg).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            mods[".".join(parts)] = f
    return mods


MODULES = _modules()


def _absolute(module: str | None, level: int, importer: str, is_package: bool) -> str:
    if not level:
        return module or ""
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _ours(name: str) -> str | None:
    """The module of ours that `name` (a module or a name inside one) resolves to."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(module: str) -> list[tuple[str, int]]:
    """(imported module of ours, line) for every import statement anywhere in `module`."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), filename=str(path))
    out: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node.module, node.level, module, path.name == "__init__.py")
            # `from pkg import sub` imports pkg (its __init__) and, if sub is a module, sub
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            target = _ours(name)
            if target is not None and target != module:
                out.append((target, node.lineno))
    return sorted(set(out))


def layer_table() -> list[tuple[int, list[str]]]:
    """(layer number, module prefixes) from the table under "Layers" in ARCHITECTURE.md."""
    text = ARCHITECTURE.read_text()
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        m = re.match(r"\|\s*(\d+)\s[^|]*\|([^|]*)\|", line)
        if m:
            rows.append((int(m.group(1)), re.findall(r"`([\w.]+)`", m.group(2))))
    return rows


def layer_of(module: str, table: list[tuple[int, list[str]]]) -> tuple[int, str]:
    """(layer, the prefix that placed it): the longest matching prefix wins."""
    best: tuple[int, str] | None = None
    for layer, prefixes in table:
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (
                best is None or len(p) > len(best[1])
            ):
                best = (layer, p)
    if best is None:
        raise AssertionError(f"{module} is in no row of the layer table in {ARCHITECTURE.name}")
    return best


def _where(module: str, line: int) -> str:
    path = MODULES[module]
    return f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}:{line}"


def upward_imports(table: list[tuple[int, list[str]]]) -> list[str]:
    bad = []
    for module in MODULES:
        layer, prefix = layer_of(module, table)
        for target, line in imports_of(module):
            t_layer, t_prefix = layer_of(target, table)
            if t_layer > layer:
                bad.append(
                    f"{_where(module, line)} imports {target} (layer {t_layer} above {layer})"
                )
            # inside layer 2 each package imports only itself (and layer 1)
            elif t_layer == layer == 2 and t_prefix != prefix:
                bad.append(f"{_where(module, line)} imports {target} (another layer-2 package)")
    return bad


def import_graph() -> dict[str, dict[str, int]]:
    """importer -> {imported module: line of the first import}, every module of ours.

    Importing ``a.b.c`` runs the ``__init__`` of ``a`` and ``a.b`` first, so a module outside a
    package that imports one of its modules also imports the package itself (``a.b``: edge
    added); a module inside it does not (its package is already being imported)."""
    graph: dict[str, dict[str, int]] = {}
    for module in MODULES:
        edges: dict[str, int] = {}
        for target, line in imports_of(module):
            parts = target.split(".")
            for n in range(1, len(parts) + 1):
                name = ".".join(parts[:n])
                inside = module == name or module.startswith(name + ".")
                if name in MODULES and not inside and name not in edges:
                    edges[name] = line
        graph[module] = edges
    return graph


def _cycle_through(start: str, comp: set[str], graph: dict[str, dict[str, int]]) -> list[str]:
    """A shortest import path start -> ... -> start inside the component ``comp``."""
    came: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(came[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w in comp and w not in came:
                    came[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")  # a component of >1 module has one


def import_cycles() -> list[str]:
    """Every strongly connected component of the import graph with more than one module
    (Tarjan), each told as one import cycle through it: ``a (file:line) -> b (...) -> a``."""
    graph = import_graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(comp)

    for v in MODULES:
        if v not in index:
            visit(v)
    told = []
    for comp in comps:
        path = _cycle_through(min(comp), comp, graph)
        hops = [f"{a} ({_where(a, graph[a][b])})" for a, b in itertools.pairwise(path)]
        told.append(" -> ".join([*hops, path[-1]]) + f"  [{len(comp)} modules: {sorted(comp)}]")
    return told


def test_the_layer_table_covers_every_package() -> None:
    table = layer_table()
    assert [layer for layer, _ in table] == list(range(1, len(table) + 1)), table
    for module in MODULES:
        layer_of(module, table)  # raises naming the module if no row holds it


def test_no_import_runs_against_the_layer_table() -> None:
    bad = upward_imports(layer_table())
    assert not bad, "imports against docs/ARCHITECTURE.md's layer table:\n" + "\n".join(bad)


def test_no_import_cycle_in_src() -> None:
    cycles = import_cycles()
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_a_planted_cycle_is_found_and_told(tmp_path: Path, monkeypatch) -> None:
    """The checker itself: a -> b (function-level) -> c (TYPE_CHECKING) -> a is reported with
    every hop's file and line."""
    sources = {
        "a": "from ebus_sim.analysis import probe_b\n",
        "b": "def f():\n    from . import probe_c\n",
        "c": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import ebus_sim.analysis.probe_a\n",
    }
    for name, source in sources.items():
        (tmp_path / f"probe_{name}.py").write_text(source)
        monkeypatch.setitem(
            MODULES, f"ebus_sim.analysis.probe_{name}", tmp_path / f"probe_{name}.py"
        )
    told = [c for c in import_cycles() if "probe_a" in c]
    assert len(told) == 1, told
    a, b, c = (f"ebus_sim.analysis.probe_{n}" for n in "abc")
    assert told[0].startswith(
        f"{a} ({tmp_path / 'probe_a.py'}:1) -> {b} ({tmp_path / 'probe_b.py'}:2) -> {c} ("
    ), told
    assert told[0].split("  [")[0].endswith(f":3) -> {a}"), told


# --- inside ebus_bcu: its rooms (docs/ARCHITECTURE.md, "Layers") ---------------------------------
BCU = "ebus_bcu"
#: the step's entry points, the only modules of ebus_bcu that import ebus_bcu.bcu
BCU_STEP_USERS = {"ebus_bcu.app", "ebus_bcu.design_model"}
#: what may be imported from ebus_bcu.bcu anywhere (its records live in ebus_bcu.records)
BCU_STEP_NAMES = {"step", "initial_state", "frame_signals", "frame_signals_row"}
#: what the laws may import of ebus_bcu besides the laws themselves (rows: the records' row
#: layouts, which import only records and strategy_names, and params when a view is built)
LAW_MAY_IMPORT = {
    "ebus_bcu",
    "ebus_bcu.records",
    "ebus_bcu.params",
    "ebus_bcu.rows",
    "ebus_bcu.strategy_names",
}


def _in(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def test_the_bcu_records_are_a_leaf() -> None:
    bad = [
        f"{_where('ebus_bcu.records', line)} imports {t}"
        for t, line in imports_of("ebus_bcu.records")
        if _in(t, BCU) and t != BCU
    ]
    assert not bad, "ebus_bcu.records imports ebus_bcu:\n" + "\n".join(bad)


def test_the_laws_import_no_strategy_stage_or_step() -> None:
    bad = [
        f"{_where(m, line)} imports {t}"
        for m in MODULES
        if _in(m, "ebus_bcu.laws")
        for t, line in imports_of(m)
        if _in(t, BCU) and t not in LAW_MAY_IMPORT and not _in(t, "ebus_bcu.laws")
    ]
    assert not bad, "a law imports above its room:\n" + "\n".join(bad)


def test_the_strategies_import_no_stage_or_step() -> None:
    above = ("ebus_bcu.stages", "ebus_bcu.bcu", "ebus_bcu.app", "ebus_bcu.design_model")
    bad = [
        f"{_where(m, line)} imports {t}"
        for m in MODULES
        if _in(m, "ebus_bcu.strategies")
        for t, line in imports_of(m)
        if any(_in(t, a) for a in above)
    ]
    assert not bad, "a strategy imports above its room:\n" + "\n".join(bad)


def _names_from_bcu_step(path: Path) -> list[tuple[int, str]]:
    """(line, name) of every ``from ebus_bcu.bcu import name`` (or relative) in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.module is not None:
            target = node.module if not node.level else "." * node.level + node.module
            if target in ("ebus_bcu.bcu", ".bcu") or target.endswith("ebus_bcu.bcu"):
                out += [(node.lineno, a.name) for a in node.names]
    return out


def test_only_the_step_s_entry_points_import_it_and_only_for_the_step() -> None:
    bad = [
        f"{_where(m, line)} imports ebus_bcu.bcu"
        for m in MODULES
        if _in(m, BCU) and m not in BCU_STEP_USERS
        for t, line in imports_of(m)
        if t == "ebus_bcu.bcu"
    ]
    files = [*MODULES.values(), *ROOT.glob("tests/**/*.py"), *ROOT.glob("scripts/*.py")]
    for f in sorted(set(files)):
        for line, name in _names_from_bcu_step(f):
            if name not in BCU_STEP_NAMES:
                bad.append(
                    f"{f.relative_to(ROOT)}:{line} takes {name} from ebus_bcu.bcu (its records: ebus_bcu.records)"
                )
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from ebus_sim.studies.bench import BENCH\n", "ebus_sim.studies.bench"),
        ("def f():\n    from ..studies import bench\n", "ebus_sim.studies.bench"),
        (
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import ebus_sim.cli\n",
            "ebus_sim.cli",
        ),
    ],
)
def test_the_walker_sees_every_kind_of_import(
    source: str, expected: str, tmp_path: Path, monkeypatch
) -> None:
    """The checker itself: a function-level relative import and a TYPE_CHECKING import from a
    module of layer 4 are found and flagged as upward."""
    fake = tmp_path / "probe.py"
    fake.write_text(source)
    monkeypatch.setitem(MODULES, "ebus_sim.analysis.probe", fake)
    assert expected in [t for t, _ in imports_of("ebus_sim.analysis.probe")]
    bad = [b for b in upward_imports(layer_table()) if "probe.py" in b]
    assert any(f"imports {expected} " in b for b in bad), bad
