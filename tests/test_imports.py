"""The import graph of symmrl (read from the source, nothing imported): no cycle, each
layer imports only the layers below it, no command imports another, and the eval
command names no task."""

import ast
import pathlib

import symmrl
from symmrl import envs

SRC = pathlib.Path(symmrl.__file__).parent
CLIS = {"symmrl.train", "symmrl.eval", "symmrl.view", "symmrl.plot"}


def _module_name(path: pathlib.Path) -> str:
    parts = ("symmrl",) + path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    """module -> the symmrl modules it imports (anywhere in the file, lazily too; not
    those under ``if TYPE_CHECKING:``)."""
    files = {_module_name(p): p for p in SRC.rglob("*.py")}
    graph = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        tree = ast.parse(path.read_text())
        # imports for type annotations only (``if TYPE_CHECKING:``) do not run
        typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
                       and "TYPE_CHECKING" in ast.unparse(block.test)
                       for stmt in block.body for n in ast.walk(stmt)}
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                deps.add(base)
                deps.update(f"{base}.{a.name}" for a in node.names)
        graph[name] = {d for d in deps if d in files and d != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state and (found := visit(d)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_cycle():
    graph = _graph()
    assert "symmrl.envs.legged.env" in graph and "symmrl.envs.stand_turn" in graph
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def _imports_of(prefix: str, graph) -> dict[str, set[str]]:
    return {m: deps for m, deps in graph.items() if m == prefix or m.startswith(prefix + ".")}


def test_layers_import_only_below_them():
    graph = _graph()
    tasks = {"symmrl.envs.stand_turn", "symmrl.envs.stand_turn_obs", "symmrl.envs.probe",
             "symmrl.envs.stand_turn_config", "symmrl.envs.stand_turn_eval"}
    above_robots = tasks | {"symmrl.envs.legged", "symmrl.envs.wrappers",
                            "symmrl.envs.registry", "symmrl.ppo"}
    bad = []
    for m, deps in _imports_of("symmrl.envs.robots", graph).items():
        bad += [(m, d) for d in deps if any(d == a or d.startswith(a + ".") for a in above_robots)]
    for m, deps in _imports_of("symmrl.envs.legged", graph).items():
        bad += [(m, d) for d in deps if d in tasks or d.startswith(("symmrl.envs.wrappers",
                                                                    "symmrl.ppo"))]
    for m, deps in _imports_of("symmrl.ppo", graph).items():
        bad += [(m, d) for d in deps if d.startswith("symmrl.envs")]
    for m in CLIS:
        bad += [(m, d) for d in graph[m] if d in CLIS]
    assert not bad, bad


def test_eval_names_no_task():
    """eval.py runs the task's protocol from the registry; no task name in its code."""
    tree = ast.parse((SRC / "eval.py").read_text())
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
                  and isinstance(n.body[0], ast.Expr)}
    strings = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str) and id(n) not in docstrings]
    named = sorted({t for t in envs.names() for s in strings if t in s})
    assert not named, named
