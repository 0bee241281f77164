"""The package's import graph has no cycle and every import goes down the layer table.

The graph is read from the sources (AST), so every import statement counts wherever it stands:
module level, inside a function (a lazy import is still a dependency), under ``if TYPE_CHECKING``.
``from package import name`` depends on the submodule ``package.name`` when there is one, else on
the package's ``__init__``.  The parent packages Python runs before a submodule are not counted.

Layers, top to bottom.  A module may import its own container and the containers of lower layers;
the containers of one layer are independent of each other.  A container is a package (with its
subpackages) or a module; a module belongs to the longest container that names it or a package
above it, except that ``ironbird`` (the public namespace, ``__init__.py``) contains only itself.

  0  python -m ironbird   ironbird.__main__
  1  command line         ironbird.cli: parse, call the library, print
  2  subcommands          analysis.cli_validation | analysis.cli_frequency_response | campaign.cli |
                          console.cli | fmu.cli | link.cli | phm.cli | rt.cli
  3  benchmarks           bench (times the step, the rt frames and the link demo)
  4  the public namespace ironbird (``import ironbird as ib``: simulate, Model, simulate_hifi,
                          validate, calibrate, load_campaign, ...; every name loaded lazily)
  4b health monitoring    phm (the PHM benchmark: runs campaigns, scores, baselines)
  5  applications         analysis | campaign | console | fmu | link
                          (link serves a rig through the rt executive)
  6  consumers of a model rt | hifi | io | plots
  7  the model            sim: levels, coefficient packing, Model, simulate, batch runs
  8  inputs and results   faults | scenarios | results
  9  parameters           params (faults' maps are computed from a parameter set)
 10  configuration files  config
 11  foundations          errors | _version | core (the compiled kernels import nothing outside
                          ironbird.core: numpy, numba and math only, tests/core/test_boundary.py)

Known exceptions are listed in ``EXCEPTIONS`` with their reason; an exception that no longer
matches an import fails too, so that it is deleted with the import it excused.
"""

from __future__ import annotations

import ast
from pathlib import Path

import ironbird

SRC = Path(ironbird.__file__).resolve().parent.parent
ROOT = "ironbird"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("ironbird.__main__",),
    ("ironbird.cli",),
    (
        "ironbird.analysis.cli_frequency_response",
        "ironbird.analysis.cli_validation",
        "ironbird.campaign.cli",
        "ironbird.console.cli",
        "ironbird.fmu.cli",
        "ironbird.link.cli",
        "ironbird.phm.cli",
        "ironbird.rt.cli",
    ),
    ("ironbird.bench",),
    (ROOT,),
    ("ironbird.phm",),
    ("ironbird.analysis", "ironbird.campaign", "ironbird.console", "ironbird.fmu", "ironbird.link"),
    ("ironbird.rt", "ironbird.hifi", "ironbird.io", "ironbird.plots"),
    ("ironbird.sim",),
    ("ironbird.faults", "ironbird.scenarios", "ironbird.results"),
    ("ironbird.params",),
    ("ironbird.config",),
    ("ironbird.errors", "ironbird._version", "ironbird.core"),
)

#: (importing module, imported module) -> why the import is allowed although it breaks a rule
EXCEPTIONS: dict[tuple[str, str], str] = {
    ("ironbird.results", "ironbird.plots"): "Results.plot(): the method form of plots.plot_results, "
    "imported lazily when called (plots needs Results, so it cannot live below it)",
}


# ---- the graph --------------------------------------------------------------------------------------
def package_modules(src: Path = SRC, root: str = ROOT) -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the package under ``src``."""
    mods = {}
    for path in sorted((src / root).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        mods[".".join(parts)] = path
    return mods


def _imported(node, module: str, is_package: bool, mods) -> list[str]:
    """Modules of ``mods`` one import statement of ``module`` depends on."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        base = node.module or ""
        if node.level:
            pkg = module.split(".") if is_package else module.split(".")[:-1]
            pkg = pkg[: len(pkg) - node.level + 1]
            base = ".".join(pkg + ([node.module] if node.module else []))
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
    out = []
    for name in names:
        while name and name not in mods:  # ironbird.core.layout.N_STATES -> ...layout
            name = name.rpartition(".")[0]
        if name and name != module:
            out.append(name)
    return out


def import_graph(src: Path = SRC, root: str = ROOT) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (all import statements of its source)."""
    mods = package_modules(src, root)
    graph = {}
    for module, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                deps.update(_imported(node, module, path.name == "__init__.py", mods))
        graph[module] = deps
    return graph


# ---- the rules ----------------------------------------------------------------------------------------
def container(module: str, layers=LAYERS) -> str | None:
    """The container of the layer table that holds ``module`` (longest match), or None."""
    best = None
    for c in (c for layer in layers for c in layer):
        if module == c or (c != ROOT and module.startswith(c + ".")):
            if best is None or len(c) > len(best):
                best = c
    return best


def layer_of(name: str, layers=LAYERS) -> int:
    return next(i for i, layer in enumerate(layers) if name in layer)


def layer_violations(graph, layers=LAYERS, exceptions=EXCEPTIONS) -> list[str]:
    """Imports of a container of the same layer or of a higher one ("a -> b: why")."""
    out = []
    for a in sorted(graph):
        ca = container(a, layers)
        for b in sorted(graph[a]):
            cb = container(b, layers)
            if ca == cb or (a, b) in exceptions or ca is None or cb is None:
                continue
            la, lb = layer_of(ca, layers), layer_of(cb, layers)
            if lb < la:
                out.append(f"{a} -> {b}: upward (layer {la} {ca} imports layer {lb} {cb})")
            elif lb == la:
                out.append(f"{a} -> {b}: sideways ({ca} and {cb} are independent, layer {la})")
    return out


def import_cycles(graph, exceptions=EXCEPTIONS) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), exceptions left out."""
    edges = {a: sorted(b for b in bs if (a, b) not in exceptions) for a, bs in graph.items()}
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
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
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(found)


# ---- the package --------------------------------------------------------------------------------------
GRAPH = import_graph()


def test_the_package_has_no_import_cycle():
    assert import_cycles(GRAPH) == []


def test_every_import_goes_down_the_layer_table():
    assert layer_violations(GRAPH) == []


def test_every_module_has_a_place_in_the_layer_table():
    assert [m for m in sorted(GRAPH) if container(m) is None] == []


def test_core_imports_nothing_outside_core():
    outside = [
        f"{a} -> {b}"
        for a in sorted(GRAPH)
        if a.startswith("ironbird.core")
        for b in sorted(GRAPH[a])
        if not b.startswith("ironbird.core")
    ]
    assert outside == []


def test_every_exception_still_excuses_an_import():
    stale = [edge for edge in EXCEPTIONS if edge[1] not in GRAPH.get(edge[0], ())]
    assert stale == [], "delete these EXCEPTIONS: the import is gone"


def test_the_graph_sees_module_level_function_level_and_relative_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "low.py").write_text("X = 1\n")
    (pkg / "sub" / "__init__.py").write_text("from pkg.sub import leaf\n")
    (pkg / "sub" / "leaf.py").write_text("from ..low import X\n")
    (pkg / "high.py").write_text(
        "import pkg.low\n\ndef f():\n    from pkg.sub import leaf\n    from pkg.low import X\n"
    )
    graph = import_graph(tmp_path, "pkg")
    assert graph == {
        "pkg": set(),
        "pkg.low": set(),
        "pkg.sub": {"pkg.sub.leaf"},
        "pkg.sub.leaf": {"pkg.low"},
        "pkg.high": {"pkg.low", "pkg.sub.leaf"},
    }


def test_the_rules_catch_a_cycle_an_upward_and_a_sideways_import():
    layers = (("p.cli",), ("p.a", "p.b"), ("p.low",))
    graph = {
        "p.cli": {"p.a"},
        "p.a": {"p.low"},
        "p.b": {"p.a"},
        "p.low": {"p.cli"},
        "p.a.x": {"p.a.y"},
        "p.a.y": {"p.a.x"},
    }
    assert import_cycles(graph, {}) == [["p.a", "p.cli", "p.low"], ["p.a.x", "p.a.y"]]
    assert layer_violations(graph, layers, {}) == [
        "p.b -> p.a: sideways (p.b and p.a are independent, layer 1)",
        "p.low -> p.cli: upward (layer 2 p.low imports layer 0 p.cli)",
    ]
    assert layer_violations(graph, layers, {("p.low", "p.cli"): "why"}) == [
        "p.b -> p.a: sideways (p.b and p.a are independent, layer 1)"
    ]
    assert container("p.a.x", layers) == "p.a" and container("q", layers) is None
