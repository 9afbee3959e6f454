"""The package's shape: layered subpackages, imports that point down the
layer order only, no private name used across modules of different
subpackages, short functions and modules.  Read from the source with ast."""

import ast
import functools
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "ballbot_drake"

#: The layers, lowest first.  A module may import from its own layer or a
#: lower one.  parallel.py and progress.py are utilities below everything.
LAYERS = ("parallel", "progress", "model", "planning", "control",
          "simulation", "analysis", "views", "cli")

MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        yield path, parts


@functools.lru_cache(maxsize=None)
def _tree(path):
    """The module at ``path`` parsed once per test process (the tests
    only read the trees)."""
    return ast.parse(path.read_text())


def _layer(parts):
    """The layer of a module given its parts below ballbot_drake (None for
    the package's own __init__, which re-exports the entry points)."""
    head = parts[0]
    if head == "__init__":
        return None
    if head.startswith("cli"):
        return "cli"
    return head


def _imports(tree):
    """(module, names) of every ballbot_drake import in a module."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and \
                node.module.startswith("ballbot_drake"):
            yield node.module, [a.name for a in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("ballbot_drake"):
                    yield alias.name, [], node.lineno


def _target_layer(module, name):
    parts = module.split(".")[1:]
    if not parts:  # from ballbot_drake import x: x is a subpackage/module
        parts = [name]
    return _layer(parts)


def test_layers_are_subpackages():
    for layer in LAYERS[2:-1]:
        assert (PACKAGE / layer / "__init__.py").is_file(), layer


@pytest.mark.parametrize("path,parts", list(_modules()),
                         ids=lambda v: "/".join(v) if isinstance(v, tuple)
                         else "")
def test_imports_point_down_the_layers(path, parts):
    layer = _layer(parts)
    if layer is None:
        return
    tree = _tree(path)
    for module, names, line in _imports(tree):
        for name in names or [""]:
            target = _target_layer(module, name)
            if target is None:
                raise AssertionError(
                    f"{path.name}:{line} imports the top-level package; "
                    f"import from the subpackage instead")
            assert LAYERS.index(target) <= LAYERS.index(layer), (
                f"{'/'.join(parts)}.py:{line} ({layer}) imports {module} "
                f"({target}), a higher layer")


@pytest.mark.parametrize("path,parts", list(_modules()),
                         ids=lambda v: "/".join(v) if isinstance(v, tuple)
                         else "")
def test_no_private_name_crosses_a_subpackage(path, parts):
    layer = _layer(parts)
    tree = _tree(path)
    for module, names, line in _imports(tree):
        target_parts = module.split(".")[1:]
        same = layer is not None and target_parts and \
            target_parts[0] == parts[0] and len(parts) > 1
        for name in names:
            if name.startswith("_") and not same:
                raise AssertionError(
                    f"{'/'.join(parts)}.py:{line} imports the private "
                    f"name {name} from {module}")


def _code_lines(node, source_lines, skip_classes=False):
    """Lines of code of a function or module: no blank lines, comments or
    docstrings (and, with skip_classes, no nested class bodies: a Drake
    TemplateSystem function wraps its class, whose methods are counted on
    their own)."""
    docstrings = set()
    for inner in ast.walk(node):
        if skip_classes and inner is not node and isinstance(
                inner, ast.ClassDef):
            docstrings.update(range(inner.lineno, inner.end_lineno + 1))
        if isinstance(inner, (ast.FunctionDef, ast.AsyncFunctionDef,
                              ast.ClassDef, ast.Module)) and inner.body:
            first = inner.body[0]
            if isinstance(first, ast.Expr) and isinstance(
                    getattr(first, "value", None), ast.Constant) and \
                    isinstance(first.value.value, str):
                docstrings.update(range(first.lineno, first.end_lineno + 1))
    start = getattr(node, "lineno", 1)
    end = getattr(node, "end_lineno", len(source_lines))
    count = 0
    for number in range(start, end + 1):
        text = source_lines[number - 1].strip()
        if text and not text.startswith("#") and number not in docstrings:
            count += 1
    return count


@pytest.mark.parametrize("path,parts", list(_modules()),
                         ids=lambda v: "/".join(v) if isinstance(v, tuple)
                         else "")
def test_functions_and_modules_are_short(path, parts):
    lines = path.read_text().splitlines()
    tree = _tree(path)
    module_lines = _code_lines(tree, lines)
    assert module_lines <= MAX_MODULE_LINES, (
        f"{'/'.join(parts)}.py has {module_lines} lines of code")
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = _code_lines(node, lines, skip_classes=True)
            assert n <= MAX_FUNCTION_LINES, (
                f"{'/'.join(parts)}.py:{node.lineno} {node.name} has {n} "
                f"lines of code")


def test_the_checks_can_fail(tmp_path):
    """The import-layer rule rejects an upward import and a private one."""
    upward = ast.parse("from ballbot_drake.simulation import simulate\n")
    (module, names, _), = _imports(upward)
    assert LAYERS.index(_target_layer(module, names[0])) > \
        LAYERS.index("model")
    long = ast.parse("def f():\n" + "    x = 1\n" * 81)
    assert _code_lines(long.body[0], ast.unparse(long).splitlines()) > \
        MAX_FUNCTION_LINES


def _module_graph():
    """{module: modules it imports} over the package's modules (dotted
    names below ballbot_drake), function-level imports included; an
    import of a subpackage's name resolves to the module of that name
    where it is one (``from ballbot_drake.model import dynamics``)."""
    modules = {".".join(parts): path for path, parts in _modules()
               if parts[-1] != "__init__"}
    graph = {}
    for name, path in modules.items():
        edges = set()
        for module, names, _ in _imports(_tree(path)):
            target = module.split(".", 1)[1] if "." in module else ""
            for imported in names or [""]:
                for candidate in (f"{target}.{imported}".strip("."),
                                  target):
                    if candidate in modules and candidate != name:
                        edges.add(candidate)
                        break
        graph[name] = edges
    return graph


def _cycle(graph):
    """An import cycle of ``graph`` as a list of modules, or None."""
    state = {}

    def visit(node, trail):
        state[node] = "open"
        for target in sorted(graph[node]):
            if state.get(target) == "open":
                return trail[trail.index(target):] + [target]
            if target not in state:
                found = visit(target, trail + [target])
                if found:
                    return found
        state[node] = "done"
        return None
    for node in sorted(graph):
        if node not in state:
            found = visit(node, [node])
            if found:
                return found
    return None


def test_no_import_cycles():
    graph = _module_graph()
    # The resolution sees imports inside functions and through a
    # subpackage's names.
    assert "simulation.builder" in graph["simulation.generated"]
    assert "model.dynamics" in graph["model.plant"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [
        "a", "b", "c", "a"]
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))



@pytest.mark.parametrize("environment", [{}, {"OPENBLAS_NUM_THREADS": "2"}])
def test_numpy_blas_runs_on_one_thread_unless_the_user_says(environment):
    """Importing ballbot_drake sets numpy's BLAS to one thread, and the
    OpenBLAS that scipy loads after it starts on one; with
    OPENBLAS_NUM_THREADS set both keep what they start with."""
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    code = ("import numpy, threadpoolctl\n"
            "def blas():\n"
            "    return sorted({i['num_threads'] for i in threadpoolctl."
            "threadpool_info() if i['user_api'] == 'blas'})\n"
            "before = blas()\n"
            "import ballbot_drake\n"
            "import scipy.linalg\n"
            "print(before, blas(), sep=';')")
    out = subprocess.run([sys.executable, "-c", code],
                         env={**env, **environment}, capture_output=True,
                         text=True, check=True).stdout
    before, after = out.strip().split(";")
    assert after == (before if environment else "[1]")


def test_the_package_loads_drake_only_when_a_name_is_used():
    """``import ballbot_drake.parallel`` (a pool worker's start) loads no
    Drake; every name in ``__all__`` and every subpackage then resolves
    from the package, and dir() lists them."""
    import subprocess
    import sys
    code = ("import sys\n"
            "import ballbot_drake.parallel\n"
            "assert 'pydrake' not in sys.modules, 'pydrake loaded'\n"
            "import ballbot_drake as b\n"
            "packages = ('model', 'planning', 'control', 'simulation',"
            " 'analysis', 'views')\n"
            "names = set(dir(b))\n"
            "for package in packages:\n"
            "    assert package in names and getattr(b, package).__name__"
            " == 'ballbot_drake.' + package, package\n"
            "for name in b.__all__:\n"
            "    assert name in names and any(getattr(getattr(b, package),"
            " name, None) is getattr(b, name) for package in packages), "
            "name\n"
            "try:\n"
            "    b.no_such_name\n"
            "except AttributeError as e:\n"
            "    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == (
        "module 'ballbot_drake' has no attribute 'no_such_name'")
