"""The package's modules import each other without a cycle (issue 20's layering).

Every import of a wbwarp module is read from the source, the lazy ones inside functions and
the ``TYPE_CHECKING`` ones included: a cycle among them, even one that only a function's
import closes, means two modules that cannot be understood, tested or moved apart.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "wbwarp"


def modules() -> dict[str, Path]:
    """Dotted name -> file of every module and package of wbwarp."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imported(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The wbwarp modules that ``name`` imports anywhere in its source."""
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in known}
        elif isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("wbwarp")):
            base = here[:len(here) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:  # ``from . import interrupts`` is the module; ``from .x import f``, x
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in known else target)
    return (out & known.keys()) - {name}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_cycle_finder_finds_a_cycle_closed_by_a_lazy_import(tmp_path: Path) -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "records.py").write_text("def f():\n    from .continuation import g\n")
    (pkg / "continuation.py").write_text("from . import records\nfrom .records import f\n")
    known = {"pkg.records": pkg / "records.py", "pkg.continuation": pkg / "continuation.py"}
    graph = {name: imported(name, path, known) for name, path in known.items()}
    assert graph == {"pkg.records": {"pkg.continuation"}, "pkg.continuation": {"pkg.records"}}
    assert cycles(graph) == [["pkg.continuation", "pkg.records"]]


def test_no_two_modules_import_each_other() -> None:
    known = modules()
    assert len(known) > 100
    graph = {name: imported(name, path, known) for name, path in known.items()}
    assert sum(map(len, graph.values())) > 300  # the imports are read
    assert cycles(graph) == []
