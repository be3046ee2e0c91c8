"""The core's import graph: no module of ``coord_ros.core`` imports one that imports it back,
at module level or inside a function (where an import would only hide the circle), and the
core imports no ROS."""
import ast
from pathlib import Path

CORE = Path(__file__).parents[1] / 'coord_ros' / 'core'


def _module(path):
    parts = path.relative_to(CORE.parents[1]).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _imports(path, name):
    """Every module ``path`` imports (absolute names), wherever the import statement is."""
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module is not None:
            base = node.module
            if node.level:
                up = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(up + [node.module])
            out.add(base)
            out.update(f'{base}.{a.name}' for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _graph():
    paths = {_module(p): p for p in CORE.rglob('*.py')}
    return {name: {m for m in _imports(p, name) if m in paths and m != name}
            for name, p in paths.items()}, paths


def _cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_core_has_no_import_circle():
    graph, _ = _graph()
    assert len(graph) > 30                   # every module of the core was read
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_planted_circle():
    graph, _ = _graph()
    graph = {k: set(v) for k, v in graph.items()}
    graph['coord_ros.core.row_rule'].add('coord_ros.core.motion')     # motion imports it
    assert any('coord_ros.core.row_rule' in c and 'coord_ros.core.motion' in c
               for c in _cycles(graph))


def test_the_core_imports_no_ros():
    _, paths = _graph()
    for name, path in paths.items():
        ros = {m for m in _imports(path, name) if m.split('.')[0] in ('rclpy', 'rosbags')}
        assert not ros, (name, ros)


def test_a_scenario_without_formulas_does_not_import_sympy():
    """sympy costs about half a second of every process that imports it (each robot's, on a
    fleet's shared machine): a node and a scenario of numbers and goals do without it; the
    first formula brings it in."""
    import subprocess
    import sys
    code = ('import sys, coord_ros.cli, coord_ros.nodes.distributed_node\n'
            'from coord_ros.core.scenario import load_scenario\n'
            "load_scenario('config/scenarios/swap_sixteen_mixed.yaml')\n"
            "print('sympy' in sys.modules)\n"
            "load_scenario('config/scenarios/two_unicycles.yaml')\n"
            "print('sympy' in sys.modules)\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1], check=True).stdout.split()
    assert out == ['False', 'True']
