"""The layers: no import climbs to a higher layer, no import cycle, no module too long; benchmarks are leaves.

The layers, lowest first (docs/architecture.md): shared types, the config schema (no physics), the
command lines over it, the vehicle's dynamics, the task (the pure environment), policies, the
rollout and its metrics, the SAC algorithm, the learning that composes them (trainer, buffer,
demonstrations), then the rooms by job: run folders on disk, paired evaluation, the training loop,
export, experiments (study, sweeps), and the adapters. A module may import its own layer and those below.
A benchmark is a leaf: it imports the package, never another benchmark or a test, and no test imports it.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "auvjax"
MAX_LINES = 500  # no module of the package over 500 lines: a module holds one meaning, not a size
MAX_FUNCTION_LINES = 80  # no function over 80 lines, its nested functions not counted (they are counted apart)
MAX_PACKAGE_LINES = 1500  # no package (a folder of modules) over about 1,500

LAYERS = (  # (layer, the modules or packages in it), lowest first
    ("types", ("auvjax.types", "auvjax.materialize", "auvjax.vehicles")),
    ("config", ("auvjax.config",)),
    ("dynamics", ("auvjax.dynamics",)),
    ("task", ("auvjax.task",)),
    ("policies", ("auvjax.policies",)),
    ("rollout", ("auvjax.rollout", "auvjax.metrics")),
    ("sac", ("auvjax.sac",)),
    ("learning", ("auvjax.learning",)),
    ("files", ("auvjax.files",)),
    ("cli", ("auvjax.cli",)),
    ("evaluation", ("auvjax.evaluation",)),
    ("identification", ("auvjax.identification",)),
    ("training", ("auvjax.training",)),
    ("export", ("auvjax.export",)),
    ("experiments", ("auvjax.experiments",)),
    ("adapters", ("auvjax.gym", "auvjax.gym_validation", "auvjax.api", "auvjax.readme", "auvjax.pages",
                  "auvjax.page_tables")),
)


def module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    for rank, (_, members) in enumerate(LAYERS):
        if any(module == m or module.startswith(m + ".") for m in members):
            return rank
    raise AssertionError(f"{module} is in no layer of LAYERS: add it there")


def imported_modules(module: str, top_level_only: bool = False) -> set[str]:
    """The auvjax modules `module` imports (`from auvjax.x import y` counts auvjax.x.y when y is a module)."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("auvjax"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("auvjax") and not node.level:
            for alias in node.names:
                child = f"{node.module}.{alias.name}"
                found.add(child if child in MODULES else node.module)
    return {name for name in found if name in MODULES and name != module}


def test_every_module_is_in_a_layer():
    for module in MODULES:
        if module != "auvjax":
            layer_of(module)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "auvjax"))
def test_no_import_climbs_a_layer(module):
    climbing = [(other, LAYERS[layer_of(other)][0]) for other in sorted(imported_modules(module))
                if other != "auvjax" and layer_of(other) > layer_of(module)]
    assert not climbing, f"{module} (layer {LAYERS[layer_of(module)][0]}) imports a higher layer: {climbing}"


def assert_no_cycle(graph: dict[str, set[str]], what: str) -> None:
    """AssertionError naming the first import cycle of `graph` ({name: the names it imports}), depth first."""
    state: dict[str, str] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = "open"
        for other in sorted(graph[name]):
            if state.get(other) == "open":
                raise AssertionError(f"import cycle{what}: {' -> '.join(path + [name, other])}")
            if other not in state:
                visit(other, path + [name])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [])


def test_no_import_cycle_between_modules():
    assert_no_cycle({module: imported_modules(module) - {"auvjax"} for module in MODULES}, "")


def test_no_two_packages_import_each_other():
    package = lambda module: module.rsplit(".", 1)[0] if MODULES[module].name != "__init__.py" else module
    edges = {(package(m), package(o)) for m in MODULES for o in imported_modules(m) if package(m) != package(o)}
    mutual = sorted((a, b) for a, b in edges if (b, a) in edges and a < b and "auvjax" not in (a, b))
    assert not mutual, f"packages importing each other: {mutual}"


def test_no_module_is_too_long():
    long = {module: n for module, path in MODULES.items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines (split them by what they hold): {long}"


def own_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """A function's lines without those of the functions and classes defined inside it."""
    nested = [child for child in ast.walk(node) if child is not node
              and isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]
    outermost = [n for n in nested if not any(o is not n and o.lineno <= n.lineno and n.end_lineno <= o.end_lineno
                                               for o in nested)]
    inner = sum(n.end_lineno - n.lineno + 1 for n in outermost)
    return node.end_lineno - node.lineno + 1 - inner


def long_functions(source: str) -> dict[str, int]:
    """{name: own lines} of the functions of `source` over MAX_FUNCTION_LINES."""
    return {node.name: n for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and (n := own_lines(node)) > MAX_FUNCTION_LINES}


def test_no_function_is_too_long():
    long = {f"{module}.{name}": n for module, path in MODULES.items()
            for name, n in long_functions(path.read_text(encoding="utf-8")).items()}
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines of their own (split them by step): {long}"


def test_the_function_check_sees_a_long_function():
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    nested = "".join(f"        y{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    assert long_functions(f"def f():\n{body}") == {"f": MAX_FUNCTION_LINES + 1}
    assert long_functions(f"def g():\n    def h():\n{nested}    return h\n") == {"h": MAX_FUNCTION_LINES + 1}


def test_no_package_is_too_large():
    sizes: dict[str, int] = {}
    for module, path in MODULES.items():
        if path.parent != PACKAGE:  # a module of a package folder (auvjax/task/env.py), not auvjax/rollout.py
            package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
            sizes[package] = sizes.get(package, 0) + len(path.read_text(encoding="utf-8").splitlines())
    large = {package: n for package, n in sizes.items() if n > MAX_PACKAGE_LINES}
    assert not large, f"packages over {MAX_PACKAGE_LINES} lines (split them by job): {large}"


def test_the_checks_see_a_climbing_import(tmp_path, monkeypatch):
    """The layer check fails on a module that imports a higher layer (a check that cannot fail is no check)."""
    bad = tmp_path / "auvjax" / "task" / "bad.py"
    bad.parent.mkdir(parents=True)
    bad.write_text("from auvjax.training import loop\n", encoding="utf-8")
    monkeypatch.setitem(MODULES, "auvjax.task.bad", bad)
    with pytest.raises(AssertionError, match="imports a higher layer"):
        test_no_import_climbs_a_layer("auvjax.task.bad")


REPO = PACKAGE.parent
SCRIPTS = {path.relative_to(REPO / "benchmarks").with_suffix("").as_posix().replace("/", "."): path
           for path in sorted((REPO / "benchmarks").rglob("*.py"))}  # the benchmarks by their import name


def _script_imports(path: pathlib.Path) -> set[str]:
    """The names a script imports (every `import a.b` and `from a.b import c` as a.b and a.b.c)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


TESTS = sorted((REPO / "tests").rglob("*.py"))
TEST_NAMES = {path.stem for path in TESTS} | {path.name for path in (REPO / "tests").iterdir() if path.is_dir()}
LOADERS = {"import_module", "spec_from_file_location", "load_script", "run_path", "run_module"}  # import by name


def _loaded_names(path: pathlib.Path) -> set[str]:
    """What a file loads by a string: importlib.import_module("x"), spec_from_file_location(_, "benchmarks/x.py"),
    load_script("benchmarks/x.py"), runpy's run_path / run_module (each string argument, as written)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call):
            name = getattr(node.func, "attr", None) or getattr(node.func, "id", None)
            if name in LOADERS:
                found.update(arg.value for arg in ast.walk(node) if isinstance(arg, ast.Constant)
                             and isinstance(arg.value, str))
    return found


def benchmark_edges(path: pathlib.Path) -> list[str]:
    """The benchmarks and test modules a benchmark script imports or loads (a benchmark is a leaf: none)."""
    names = _script_imports(path) | _loaded_names(path)
    return sorted(n for n in names if n in SCRIPTS or n.split(".")[0] in TEST_NAMES | {"tests"}
                  or "benchmarks/" in n or n.startswith("tests/"))


def benchmarks_a_test_loads(path: pathlib.Path) -> list[str]:
    """The benchmarks a test imports or loads by name (running one as a subprocess is no import)."""
    names = _script_imports(path) | _loaded_names(path)
    return sorted(n for n in names if n in SCRIPTS or ("benchmarks/" in n and n.endswith(".py")))


def test_no_benchmark_imports_another_benchmark_or_a_test():
    edges = {name: found for name, path in SCRIPTS.items() if (found := benchmark_edges(path))}
    assert not edges, f"benchmarks importing a benchmark or a test (a benchmark imports the package only): {edges}"


def test_no_test_imports_a_benchmark():
    loads = {str(path.relative_to(REPO)): found for path in TESTS if (found := benchmarks_a_test_loads(path))}
    assert not loads, f"tests importing a benchmark (run it as a subprocess, or test the package's code): {loads}"


def test_the_benchmark_checks_see_an_import(tmp_path):
    """Both checks fail on a benchmark importing a sibling or an oracle, and on a test loading a benchmark."""
    script, test = tmp_path / "bench.py", tmp_path / "test_x.py"
    script.write_text("import env_throughput\nfrom oracles import numpy_reference\n", encoding="utf-8")
    assert benchmark_edges(script) == ["env_throughput", "oracles", "oracles.numpy_reference"]
    test.write_text('import importlib\nimport faults\nm = importlib.import_module("selection")\n'
                    'n = load_script("benchmarks/thesis_ablation.py")\n'
                    'subprocess.run([sys.executable, "benchmarks/faults.py"])\n', encoding="utf-8")
    assert benchmarks_a_test_loads(test) == ["benchmarks/thesis_ablation.py", "faults", "selection"]


def test_no_python_file_of_the_repository_edits_sys_path():
    folders = ("auvjax", "benchmarks", "tests", "examples")
    files = [*REPO.glob("*.py"), *(path for folder in folders for path in (REPO / folder).rglob("*.py"))]
    editing = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", None) == "sys":
                editing.append(str(path.relative_to(REPO)))
                break
    assert not editing, f"sys.path used (the editable install and pytest's pythonpath provide imports): {editing}"
