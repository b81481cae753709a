"""Package-level promises: the core imports no RL library and none of its consumers, its
import graph has no cycle, the command line loads its consumers' commands lazily; the
benchmark runs."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "conjugation_env"
#: The packages that use conjugation_env: it must never import them.
CONSUMERS = ("agents", "training")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute name of ``from [.]*X import ...`` in ``module``."""
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base[:len(base) - node.level + (1 if is_package else 0)]
    return ".".join([*base, *([node.module] if node.module else [])])


def _imports(module: str, path: Path, modules: dict[str, Path]) -> dict[str, set[str]]:
    """``{"module": ..., "deferred": ...}``: the absolute names ``module`` imports at
    module level (run when it is imported; ``if TYPE_CHECKING:`` blocks left out: they
    never run) and inside functions (run later, when called).

    ``from P import n`` counts as importing ``P.n`` when that is a module of the
    package, else ``P``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_package = path.name == "__init__.py"
    found: dict[str, set[str]] = {"module": set(), "deferred": set()}

    def visit(node: ast.AST, where: str) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.orelse:
                visit(child, where)
            return
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            where = "deferred"
        if isinstance(node, ast.Import):
            found[where].update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, is_package, node)
            for a in node.names:
                sub = f"{base}.{a.name}"
                found[where].add(sub if sub in modules else base)
        for child in ast.iter_child_nodes(node):
            visit(child, where)

    visit(tree, "module")
    return found


def test_the_library_never_imports_its_consumers():
    """Not at module level, not inside a function: conjugation_env works without
    agents and training installed, and they may import anything of it."""
    modules = _modules()
    bad = []
    for name, path in modules.items():
        found = _imports(name, path, modules)
        for imported in sorted(found["module"] | found["deferred"]):
            if imported.split(".")[0] in CONSUMERS:
                bad.append(f"{name} imports {imported}")
    assert not bad, bad


def test_the_import_graph_has_no_cycle():
    """Module-level imports of conjugation_env's modules form no cycle.

    Imports inside functions are left out: they run when the function is
    called, after both modules have been imported, so they cannot leave a
    module half-initialised (they are the usual way to defer a heavy import).
    """
    modules = _modules()
    graph = {name: {m for m in _imports(name, path, modules)["module"] if m in modules}
             for name, path in modules.items()}
    assert "conjugation_env.sim.simulator" in graph["conjugation_env.runs"]  # sanity
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(name: str, path: list[str]) -> None:
        state[name] = 1
        for nxt in sorted(graph[name]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*path[path.index(nxt):], nxt]))
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not cycles, cycles


def _modules_after(code: str) -> list[str]:
    """Top-level packages among CONSUMERS and the RL libraries imported by ``code``
    run in a fresh interpreter."""
    probe = (f"import sys\n{code}\n"
             "watch = ('agents', 'training', 'gymnasium', 'pettingzoo', 'stable_baselines3', "
             "'torch')\n"
             "print(sorted({m.split('.')[0] for m in sys.modules} & set(watch)))")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    return ast.literal_eval(res.stdout.strip().splitlines()[-1])


def test_simulator_core_imports_no_rl_library():
    assert _modules_after("import conjugation_env.sim, conjugation_env.cli") == []


def test_help_and_run_import_no_consumer_and_no_torch(tmp_path):
    """``conjugation-env --help`` lists train and evaluate from their entry points
    without importing them; ``conjugation-env run`` imports neither them nor torch."""
    call = ("from conjugation_env.cli import main\n"
            "try:\n    main({args!r})\nexcept SystemExit as e:\n    assert not e.code, e.code")
    assert _modules_after(call.format(args=["--help"])) == []
    run = ["run", "plain", "--minutes", "2", "--out", str(tmp_path), "--no-progress"]
    assert _modules_after(call.format(args=run)) == []


def test_overhead_benchmark_prints_a_ratio_last():
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "overhead.py"), "--cells",
                          "120", "--rounds", "1", "--steps", "3"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    last = res.stdout.strip().splitlines()[-1]
    assert last.startswith("ratio=") and float(last.split("=")[1]) > 0
