"""The code's shape: the style check passes, no module imports itself back through another,
the packages import only downward, and long modules say why they are long."""
import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = ('maglev_msgs_py', 'maglev_plant', 'maglev_controller', 'maglev_tools')  # bottom up
LONG = 400            # lines; a longer module needs a reason at its top
REASON = 'Why one module:'


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((SRC / pkg / pkg).rglob('*.py')):
            parts = f.relative_to(SRC / pkg).with_suffix('').parts
            name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
            out[name] = f
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports anywhere (also inside functions and under
    ``if TYPE_CHECKING:``: a circle of type hints is a circle of concepts too)."""
    mods = _modules()
    graph = {m: set() for m in mods}
    for name, path in mods.items():
        tree = ast.parse(path.read_text())
        package = name if path.name == '__init__.py' else name.rpartition('.')[0]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                graph[name].update(a.name for a in node.names if a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split('.')[:len(package.split('.')) - node.level + 1]
                    target = '.'.join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ''
                for a in node.names:
                    full = f'{target}.{a.name}'
                    if full in mods:
                        graph[name].add(full)
                    elif target in mods:
                        graph[name].add(target)
        graph[name].discard(name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    found = cycles(import_graph())
    assert not found, f'import cycles (also through imports inside functions): {found}'


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert cycles({'a': {'b'}, 'b': set()}) == []


def test_packages_import_only_downward():
    """maglev_msgs_py <- maglev_plant <- maglev_controller <- maglev_tools."""
    rank = {p: i for i, p in enumerate(PACKAGES)}
    up = [f'{m} imports {t}' for m, targets in import_graph().items() for t in targets
          if rank[t.split('.')[0]] > rank[m.split('.')[0]]]
    assert not up


def test_long_modules_say_why():
    long = []
    for name, path in _modules().items():
        text = path.read_text()
        n = text.count('\n')
        doc = ast.get_docstring(ast.parse(text)) or ''
        if n > LONG and REASON not in doc:
            long.append(f'{name} ({n} lines)')
    assert not long, (f'modules over {LONG} lines without "{REASON} ..." in their docstring: '
                      f'{long}; split them or write the reason')


def test_ruff_is_clean():
    ruff = shutil.which('ruff', path=str(Path(sys.executable).parent))
    if ruff is None:
        pytest.skip('ruff is not installed in this environment (requirements.txt pins it; '
                    '`make build` installs it)')
    res = subprocess.run([ruff, 'check', '--no-cache', str(ROOT)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
