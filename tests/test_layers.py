"""The package is layered: each module imports only modules of its own layer or below, in the
order of ``LAYERS`` (errors, paths, fetch → osim → bridge → data → physics → problem → solve →
analysis → configuration → study → CLI)."""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "predgait"

#: lowest first; modules of one tuple form one layer
LAYERS = (
    ("errors", "cache", "paths", "fetch", "tomlfile"),   # fetch: the data lookup's last step (pinned GitHub files)
    ("osim",),
    ("bridge",),            # the only OpenSim user (in a subprocess); caches path samples
    ("data",),
    ("physics",),
    ("problem",),
    ("solve",),
    ("analysis",),
    ("scenario", "scenario_osim", "scenario_tables", "scenario_checks", "scenario_setup",
     "scenario_guesses"),   # TOML configuration → typed settings
    ("study",),
    ("cli", "__init__", "__main__"),
)
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}


def _layer(rel: Path) -> str:
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imported_layers(path: Path, rel: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = list(rel.parts[:-1])
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                target = base + (node.module.split(".") if node.module else [node.names[0].name])
            elif node.module and node.module.split(".")[0] == "predgait":
                target = node.module.split(".")[1:] or [node.names[0].name]
            else:
                continue
            yield target[0], node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "predgait" and len(parts) > 1:
                    yield parts[1], node.lineno


def test_every_module_belongs_to_a_layer():
    unknown = sorted({_layer(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")} - set(RANK))
    assert not unknown, f"add these to LAYERS: {unknown}"


def test_modules_import_only_their_layer_or_below():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        own = _layer(rel)
        for target, line in _imported_layers(path, rel):
            if target in RANK and RANK[target] > RANK[own]:
                bad.append(f"{rel}:{line} ({own}) imports {target}")
    assert not bad, "\n".join(bad)


def test_the_optimization_side_never_imports_opensim():
    """OpenSim and pip's CasADi cannot share a process: only the bridge may name it."""
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] == "bridge":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else []
            bad += [f"{rel}:{node.lineno}" for n in names if n.split(".")[0] == "opensim"]
    assert not bad, bad


def _module_of(parts: list[str]) -> str | None:
    """The module (dotted, under the package) that ``parts`` names, if it is one of ours."""
    for n in (len(parts), len(parts) - 1):   # a module, or a name in one
        sub = parts[:n]
        if sub and (PACKAGE.joinpath(*sub).with_suffix(".py").is_file()):
            return ".".join(sub)
        if sub and (PACKAGE.joinpath(*sub) / "__init__.py").is_file():
            return ".".join(sub + ["__init__"])
    return None


def _module_imports(path: Path, rel: Path) -> set[str]:
    pkg = list(rel.parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                stem = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "predgait":
                stem = node.module.split(".")[1:]
            else:
                continue
            for a in node.names:   # `from . import x` names a module, `from .m import f` a name in one
                m = _module_of(stem + [a.name])
                if m is not None:
                    out.add(m)
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "predgait" and (m := _module_of(parts[1:])) is not None:
                    out.add(m)
    return out


def test_no_import_cycles():
    """No two modules import each other, directly or through others (function-level imports
    included: they only defer a cycle)."""
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        graph[".".join(rel.with_suffix("").parts)] = _module_imports(path, rel)
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):   # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles
