"""Import architecture of the three packages: no import cycles, a one-way layer order.

Every ``.py`` file under ``mrpquad_ctrl/``, ``models/`` (``mrpquad_models``) and
``fmu_export/`` (``mrpquad_fmu``) is parsed with :mod:`ast`; relative and absolute imports of
project modules become edges of a module graph. Module-level imports must be acyclic;
module-level and function-level imports must respect the layers of :data:`LAYERS`.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Import name -> folder of each project package.
PACKAGES = {"mrpquad_ctrl": "mrpquad_ctrl", "mrpquad_models": "models", "mrpquad_fmu": "fmu_export"}

#: Layers, lowest first: a module may import only modules of its own or a lower layer.
#: An entry names a module or, with a trailing ".", every module of a package.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("mrpquad_ctrl.signals", "mrpquad_ctrl.errors", "mrpquad_ctrl._version"),
    ("mrpquad_ctrl.params", "mrpquad_ctrl.rotations", "mrpquad_ctrl.trajectory", "mrpquad_ctrl",
     "mrpquad_ctrl.fmi", "mrpquad_ctrl.vehicles", "mrpquad_ctrl.vehicle_file",
     "mrpquad_ctrl.tuning_rule",
     "mrpquad_ctrl.flat", "mrpquad_ctrl.reference_tape", "mrpquad_ctrl.tune_grids",
     "mrpquad_models", "mrpquad_models."),
    ("mrpquad_ctrl.law",),
    ("mrpquad_ctrl.hybrid",),
    ("mrpquad_ctrl.iosys", "mrpquad_ctrl.flow", "mrpquad_ctrl.adapters", "mrpquad_ctrl.adapters.",
     "mrpquad_ctrl.baselines", "mrpquad_ctrl.baselines.", "mrpquad_ctrl.controllers"),
    ("mrpquad_ctrl.simulate", "mrpquad_ctrl.metrics", "mrpquad_ctrl.scenarios",
     "mrpquad_ctrl.scenario_schema",
     "mrpquad_ctrl.plots", "mrpquad_ctrl.progress", "mrpquad_ctrl.studies",
     "mrpquad_ctrl.studies."),
    ("mrpquad_ctrl.analysis", "mrpquad_ctrl.analysis.", "mrpquad_ctrl.cosim",
     "mrpquad_ctrl.cosim.", "mrpquad_fmu", "mrpquad_fmu.",
     "mrpquad_ctrl.campaigns", "mrpquad_ctrl.campaigns.", "mrpquad_ctrl.flight_logs",
     "mrpquad_ctrl.identify"),
    ("mrpquad_ctrl.cli", "mrpquad_ctrl.cli.", "mrpquad_ctrl.__main__"),
)
#: What mrpquad_models may import from mrpquad_ctrl.
MODELS_MAY_IMPORT = {"mrpquad_ctrl.signals", "mrpquad_ctrl.errors", "mrpquad_ctrl.params",
                     "mrpquad_ctrl.vehicles"}
#: The only modules outside mrpquad_ctrl.cli that may import it (entry points).
CLI_ENTRY_POINTS = {"mrpquad_ctrl.__main__"}


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the three packages."""
    out = {}
    for pkg, folder in PACKAGES.items():
        for f in sorted((ROOT / folder).rglob("*.py")):
            parts = [pkg, *f.relative_to(ROOT / folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def import_edges(modules: dict[str, Path]) -> list[tuple[str, str, int, bool]]:
    """``(importer, imported, line, module_level)`` for every intra-project import."""
    edges = []
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[:len(base) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod
                           for a in node.names]
            for t in targets:
                while t and t not in modules:  # "import a.b.c" of a non-module: its package
                    t = t.rpartition(".")[0]
                if t and t != name:
                    edges.append((name, t, node.lineno, id(node) in top))
    return edges


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as ``[a, b, ..., a]``, or None if it is acyclic."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state and (cyc := visit(v)):
                return cyc
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state and (cyc := visit(u)):
            return cyc
    return None


def layer_of(module: str) -> int:
    """Index in :data:`LAYERS` of ``module`` (KeyError if it has none)."""
    for i, layer in enumerate(LAYERS):
        for entry in layer:
            if module == entry or (entry.endswith(".") and module.startswith(entry)):
                return i
    raise KeyError(module)


def layer_violations(edges) -> list[str]:
    """Messages ``importer -> imported (line)`` for edges breaking the layer rules."""
    bad = []
    for a, b, line, _ in edges:
        where = f"{a} -> {b} (line {line})"
        if layer_of(b) > layer_of(a):
            bad.append(f"{where}: layer {layer_of(a)} imports layer {layer_of(b)}")
        if (a.startswith("mrpquad_models") and b.startswith("mrpquad_ctrl")
                and b not in MODELS_MAY_IMPORT):
            bad.append(f"{where}: mrpquad_models may import only {sorted(MODELS_MAY_IMPORT)}")
        if (b == "mrpquad_ctrl.cli" or b.startswith("mrpquad_ctrl.cli.")) and not (
                a in CLI_ENTRY_POINTS or a.startswith("mrpquad_ctrl.cli")):
            bad.append(f"{where}: only entry points import the CLI")
    return bad


@pytest.fixture(scope="module")
def edges():
    return import_edges(module_files())


def test_the_graph_is_not_empty(edges):
    mods = module_files()
    assert {"mrpquad_ctrl.law", "mrpquad_ctrl.cli", "mrpquad_models.quadrotor",
            "mrpquad_fmu.slave"} <= set(mods)
    assert ("mrpquad_ctrl.law", "mrpquad_ctrl.rotations") in {(a, b) for a, b, _, _ in edges}


def test_every_module_has_a_layer():
    missing = []
    for m in module_files():
        try:
            layer_of(m)
        except KeyError:
            missing.append(m)
    assert not missing, f"modules without a layer in LAYERS: {missing}"


def test_no_cycle_among_module_level_imports(edges):
    graph: dict[str, set[str]] = {}
    for a, b, _, top in edges:
        if top:
            graph.setdefault(a, set()).add(b)
    cycle = find_cycle(graph)
    assert cycle is None, "module-level import cycle: " + " -> ".join(cycle)


def test_no_cycle_within_a_layer_even_through_deferred_imports(edges):
    """A function-level (deferred) import may not close a cycle inside one layer either --
    e.g. params.for_vehicle -> vehicles -> tuning_rule -> params, which once was one."""
    graph: dict[str, set[str]] = {}
    for a, b, _, _ in edges:
        if layer_of(a) == layer_of(b):
            graph.setdefault(a, set()).add(b)
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle (deferred imports included): " + " -> ".join(cycle)


def test_layers_are_one_way(edges):
    bad = layer_violations(edges)
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_checks_are_not_vacuous():
    """The two checks report a synthetic cycle and synthetic bad edges."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "d": {"a", "c"}}) is None
    bad = layer_violations([
        ("mrpquad_ctrl.law", "mrpquad_ctrl.simulate", 3, True),
        ("mrpquad_models.quadrotor", "mrpquad_ctrl.law", 5, False),
        ("mrpquad_ctrl.cosim.master", "mrpquad_ctrl.cli.parser", 7, False),
        ("mrpquad_ctrl.cli.simulate", "mrpquad_ctrl.simulate", 9, True),
    ])
    # law -> simulate (layer); models -> law (layer, whitelist); cosim -> cli (layer, entry)
    assert len(bad) == 5, bad
    assert bad[0].startswith("mrpquad_ctrl.law -> mrpquad_ctrl.simulate (line 3)")


def test_one_scenario_library_for_every_command(capsys):
    """simulate, compare and sweep read one library: ``simulate --list`` prints what
    ``compare --list`` prints, every name there is accepted by ``simulate``, and an unknown
    name is answered with the library's names."""
    from mrpquad_ctrl.cli import main
    from mrpquad_ctrl.errors import ScenarioError
    from mrpquad_ctrl.scenarios import SCENARIOS, get_scenario

    assert main(["simulate", "--list"]) == 0
    sim = capsys.readouterr().out
    assert main(["compare", "--list"]) == 0
    assert capsys.readouterr().out == sim
    listed = [line.split()[0] for line in sim.splitlines()]
    assert listed == list(SCENARIOS)
    assert {"paper", "hover", "figure8", "upside_down", "global"} <= set(listed)
    with pytest.raises(ScenarioError) as exc:
        get_scenario("nope")
    assert all(n in str(exc.value) for n in SCENARIOS)


def test_help_imports_no_heavy_module():
    code = ("import sys\nfrom mrpquad_ctrl.cli import main\nrc = main(['--help'])\n"
            "print(sorted(m for m in ('numba', 'control', 'matplotlib', 'fmpy', 'scipy') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout


def test_every_package_is_shipped():
    """Every folder with an ``__init__.py`` is listed in pyproject's packages (a non-editable
    install ships only those; a missing entry would pass the tests here and fail for users)."""
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(cfg["tool"]["setuptools"]["packages"])
    found = set()
    for name, folder in PACKAGES.items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base).parts
            found.add(".".join((name, *rel)))
    assert found - listed == set(), f"packages not in pyproject.toml: {sorted(found - listed)}"


def test_tune_help_counts_the_candidates_it_evaluates():
    """``mrpquad tune --help`` states each grid's size as the search enumerates it."""
    import math

    from mrpquad_ctrl.analysis.tune import _candidates
    from mrpquad_ctrl.cli.parser import build_parser
    from mrpquad_ctrl.params import ControllerParams
    from mrpquad_ctrl.tune_grids import AXES, GRIDS, grid_size

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    text = " ".join(sub.choices["tune"].format_help().split())
    for g in GRIDS:
        n = len(_candidates(ControllerParams(), g))
        assert n == grid_size(g) == 1 + math.prod(len(GRIDS[g][a]) for a in AXES)
        assert f"{g}: {n} candidates" in text, text
