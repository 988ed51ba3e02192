"""The package's shape: an acyclic import graph, the closed loop's order in one module, the public
API importable from a plain interpreter."""

import ast
import pathlib
import subprocess
import sys

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "cmsweep"


def _module_name(path):
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph():
    """module -> set of cmsweep modules it imports, at the top or inside functions."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("cmsweep"):
                for alias in node.names:      # `from cmsweep.engine import mjx` names a module
                    full = f"{node.module}.{alias.name}"
                    deps.add(full if full in modules else node.module)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("cmsweep")}
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def _cycle(graph):
    """One import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == "open":
                return stack[stack.index(dep):] + [dep]
            if dep not in state and (found := visit(dep)):
                return found
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_import_graph_is_acyclic():
    graph = import_graph()
    assert sum(map(len, graph.values())) > 100          # the parser sees the package's imports
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_chaos_step_is_written_once():
    """Reading the sensors into s (eqs 9-10) and the rule's update (eqs 4-6) happen in
    engine/loop.py only: the backends are adapters around it."""
    callers = {}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
                if name in ("sensor_value", "chaos_step"):
                    callers.setdefault(name, set()).add(str(path.relative_to(PACKAGE)))
    assert callers["sensor_value"] == {"engine/loop.py"}
    assert callers["chaos_step"] <= {"engine/loop.py", "engine/mjx.py", "engine/step_map.py"}


def test_public_api_in_a_plain_interpreter(tmp_path):
    code = ("import cmsweep; df = cmsweep.grid(a='1.5:1.6:0.1', eps='0.1', ics=2, steps=60, backend='mujoco'); "
            "print(len(df), sorted(df['a'].unique().tolist()), 'lyap_true' in df)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["4", "[1.5,", "1.6]", "True"]


# The package's layers, lowest first: a module imports only from its own layer and those below.
# The package root (its version and lazy public names), the atomic file writer, errors and the
# worker-process pool are the base.
LAYERS = (("cmsweep", "cmsweep.atomic", "cmsweep.errors", "cmsweep.processes"), ("cmsweep.model",), ("cmsweep.engine",),
          ("cmsweep.measures",), ("cmsweep.config",), ("cmsweep.pipeline",), ("cmsweep.experiments",),
          ("cmsweep.reports",), ("cmsweep.api",), ("cmsweep.cli", "cmsweep.__main__"))


def layer_of(module):
    for i, names in enumerate(LAYERS):
        if any(module == n or module.startswith(n + ".") for n in names if n != "cmsweep") or module == "cmsweep":
            return i
    raise AssertionError(f"{module} is in no layer")


def test_imports_run_from_higher_layers_to_lower():
    graph = import_graph()
    upward = {(m, d) for m, deps in graph.items() for d in deps if layer_of(d) > layer_of(m)}
    assert not upward, sorted(upward)
