"""The package's shape: imports run one way (no cycles), the fit's functions stay short.

The import graph is read from the source with :mod:`ast`: an edge for every
module-level ``import`` of a ``vida_bayes`` module (imports inside functions
are not edges: they run later, and the second test lists the ones allowed).
Importing ``a.b.c`` also runs ``a/__init__`` and ``a/b/__init__``; those edges
count for importers outside the package (inside it, the package is already
being imported).
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "vida_bayes"


def _modules() -> dict:
    """``{dotted name: path}`` of every module of the package."""
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _top_level_imports(name: str, path: Path, modules: dict) -> set:
    """The ``vida_bayes`` modules ``name`` imports at module level (statements outside functions and classes)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets = set()
    for node in tree.body:
        stmts = [node]
        if isinstance(node, ast.If):  # e.g. ``if TYPE_CHECKING:`` blocks still count
            stmts = node.body + node.orelse
        for stmt in stmts:
            if isinstance(stmt, ast.Import):
                targets |= {a.name for a in stmt.names if a.name.split(".")[0] == "vida_bayes"}
            elif isinstance(stmt, ast.ImportFrom):
                base = stmt.module or ""
                if stmt.level:
                    anchor = package.split(".")[: len(package.split(".")) - stmt.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                if base.split(".")[0] != "vida_bayes":
                    continue
                for alias in stmt.names:
                    sub = f"{base}.{alias.name}"
                    targets.add(sub if sub in modules else base)
    edges = set()
    for target in targets:
        parts = target.split(".")
        for k in range(1, len(parts) + 1):
            parent = ".".join(parts[:k])
            # a parent package of the importer is already being imported: not an edge
            if parent in modules and parent != name and not (k < len(parts) and name.startswith(parent + ".")):
                edges.add(parent)
    edges.discard("vida_bayes")  # the root only re-exports lazily
    return edges


def import_graph() -> dict:
    modules = _modules()
    return {name: _top_level_imports(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


#: cycles another part of issue 23 removes (the report's sections); delete the entry when it lands
PENDING: list = []


def test_no_import_cycles():
    found = [c for c in cycles(import_graph()) if c not in PENDING]
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


#: imports inside functions allowed in the fit, the likelihood, the phenomena and the cards: heavy or
#: optional libraries loaded where used, so that ``import vida_bayes`` stays cheap
LAZY_OK = ("emcee", "arviz", "xarray", "tqdm", "matplotlib", "scipy", "warnings")
#: the phenomena's forward simulation uses the integrator, which lives in ``simulate`` (a layer above)
#: until it moves to the core; delete these when it does
LAZY_PENDING: set = set()


def _imports_in_functions(path: Path, name: str):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    yield from (a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom):
                    base = node.module or ""
                    if node.level:
                        anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                        base = ".".join(anchor + ([base] if base else []))
                    yield base


def test_no_import_inside_a_function_dodges_a_cycle_in_the_fit_core():
    modules = _modules()
    area = [m for m in modules if m.startswith(("vida_bayes.fit", "vida_bayes.phenomena")) or m == "vida_bayes.cards"]
    bad = []
    for m in area:
        if modules[m].name in FIT_EXEMPT:
            continue
        for target in _imports_in_functions(modules[m], m):
            if target.split(".")[0] not in LAZY_OK and target not in LAZY_PENDING:
                bad.append((m, target))
    assert not bad, bad


def test_layers_below_the_fit_do_not_import_it():
    """core and cards import nothing of fit, phenomena, simulate, calibration, report or synthesis."""
    graph = import_graph()
    upper = ("vida_bayes.fit", "vida_bayes.phenomena", "vida_bayes.simulate", "vida_bayes.calibration",
             "vida_bayes.report", "vida_bayes.synthesis")
    for low in ("vida_bayes.cards", "vida_bayes.oscillator", "vida_bayes.spectral", "vida_bayes.priors"):
        bad = [m for m in graph[low] if m.startswith(upper)]
        assert not bad, (low, bad)
    fit = {m: deps for m, deps in graph.items() if m.startswith("vida_bayes.fit")}
    for m, deps in fit.items():
        bad = [d for d in deps if d.startswith(upper[1:])]
        assert not bad, (m, bad)


def _functions(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node.end_lineno - node.lineno + 1


#: fit modules another part of the work owns (the command line and the fit folder's reading and writing)
FIT_EXEMPT = {"_cli.py", "load.py", "api.py"}


def test_no_function_in_the_fit_is_over_60_lines():
    long = [(p.name, name, n) for p in sorted((ROOT / "fit").rglob("*.py")) if p.name not in FIT_EXEMPT
            for name, n in _functions(p) if n > 60]
    assert not long, long


def test_the_likelihood_modules_are_each_under_300_lines():
    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines()) for p in (ROOT / "fit" / "likelihood").glob("*.py")}
    assert sizes and max(sizes.values()) < 300, sizes
