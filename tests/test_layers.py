"""The import graph of pinped/ (every import statement, function-level ones included) flows one way:
each module imports only from its own layer or lower ones (pinped._layers.LAYERS), the graph has no
cycle, only the CLI imports click, no module outside the CLI prints, and no module imports another
package's private names."""
import ast
from pathlib import Path

import pytest

from pinped._layers import CLICK_LAYERS, FACADES, LAYERS, layer_of

ROOT = Path(__file__).resolve().parent.parent / "pinped"


def _modules():
    """{dotted name: (path, is package)} of every module under pinped/."""
    out = {}
    for f in sorted(ROOT.rglob("*.py")):
        parts = list(f.relative_to(ROOT.parent).with_suffix("").parts)
        pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if pkg else parts)] = (f, pkg)
    return out


MODULES = _modules()


def _known(name):
    """The longest prefix of ``name`` that is a pinped module."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def _targets(mod, pkg, node):
    """(dotted target, imported names) of one import statement of ``mod``."""
    if isinstance(node, ast.Import):
        return [(a.name, []) for a in node.names]
    if node.level:
        base = mod.split(".") if pkg else mod.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        prefix = ".".join(base + ([node.module] if node.module else []))
    else:
        prefix = node.module
    out = []
    for a in node.names:
        sub = f"{prefix}.{a.name}"
        out.append((sub, []) if sub in MODULES else (prefix, [a.name]))
    return out


def _dynamic_imports(mod, pkg, tree):
    """A module that calls importlib.import_module imports every pinped module its string
    constants name (absolute, or relative to its package): {first import statement: [(module, [])]}
    (attached to an import statement so that it gets a line number)."""
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and ast.unparse(n.func).endswith("import_module")]
    if not calls or mod in FACADES:
        return {}
    base = mod if pkg else mod.rsplit(".", 1)[0]

    def absolute(s):
        return base + s if s.startswith(".") else s

    names = [n for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
             and absolute(n.value) in MODULES]
    first = next(n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)))
    return {first: [(absolute(n.value), []) for n in names]}


def _parents(name):
    """The packages Python imports before ``name`` (pinped.a.b -> pinped, pinped.a)."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def import_graph():
    """{module: {imported pinped module: line}}, {module: [(line, third-party top-level name)]},
    {module: [(line, module, private name)]}; an import of pinped.a.b also imports the packages
    pinped and pinped.a."""
    graph, external, private = {}, {}, {}
    for mod, (path, pkg) in MODULES.items():
        edges, ext, priv = {}, [], []
        tree = ast.parse(path.read_text(), str(path))
        dynamic = _dynamic_imports(mod, pkg, tree)
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for target, names in _targets(mod, pkg, node) + dynamic.pop(node, []):
                if target.split(".")[0] != "pinped":
                    ext.append((node.lineno, target.split(".")[0]))
                    continue
                t = _known(target)
                for dep in _parents(t) + [t]:
                    if dep != mod and not (pkg and mod.startswith(dep + ".")) and not mod.startswith(dep + "."):
                        edges.setdefault(dep, node.lineno)
                own = mod if pkg else mod.rsplit(".", 1)[0]
                t_pkg = t if MODULES[t][1] else t.rsplit(".", 1)[0]
                for n in names:
                    if n.startswith("_") and not n.startswith("__") and t_pkg != own:
                        priv.append((node.lineno, t, n))
        graph[mod], external[mod], private[mod] = edges, ext, priv
    return graph, external, private


GRAPH, EXTERNAL, PRIVATE = import_graph()


def test_every_module_has_a_layer():
    for mod in MODULES:
        layer_of(mod)  # raises KeyError naming the module


def test_imports_point_down():
    upward = [f"{mod} ({LAYERS[layer_of(mod)][0]}) line {line} imports {dep} ({LAYERS[layer_of(dep)][0]})"
              for mod, edges in GRAPH.items() for dep, line in edges.items() if layer_of(dep) > layer_of(mod)]
    assert not upward, "upward imports:\n" + "\n".join(upward)


def _cycle():
    """One import cycle [m0, m1, ..., m0] of GRAPH, or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(GRAPH.get(m, {})):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(GRAPH):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_import_cycle():
    cycle = _cycle()
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_only_the_cli_imports_click():
    bad = [f"{mod} line {line}" for mod, ext in EXTERNAL.items() for line, name in ext
           if name == "click" and LAYERS[layer_of(mod)][0] not in CLICK_LAYERS]
    assert not bad, "click imported outside the CLI: " + ", ".join(bad)


def test_no_private_imports_across_packages():
    bad = [f"{mod} line {line}: {name} from {t}" for mod, rows in PRIVATE.items() for line, t, name in rows]
    assert not bad, "private names imported from another package:\n" + "\n".join(bad)


#: what writes to the terminal
WRITERS = ("print", "sys.stdout.write", "sys.stderr.write", "click.echo", "tqdm.write")


def _prints(path):
    """Lines of ``path`` that use print (called or passed on) or call another of WRITERS."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Name) and node.id == "print":
            out.append((node.lineno, "print"))
        elif isinstance(node, ast.Call) and ast.unparse(node.func) in WRITERS[1:]:
            out.append((node.lineno, ast.unparse(node.func)))
    return out


def test_library_modules_do_not_print():
    bad = [f"{mod} line {line}: {name}" for mod, (path, _) in MODULES.items()
           if LAYERS[layer_of(mod)][0] != "cli" for line, name in _prints(path)]
    assert not bad, "library modules write to stdout/stderr (use logging):\n" + "\n".join(bad)


def test_the_print_check_sees_calls_and_references(tmp_path):
    path = tmp_path / "probe.py"
    path.write_text("import sys\ndef f(echo=print):\n    sys.stdout.write('x')\n    tqdm.write('y')\n")
    assert sorted(_prints(path)) == [(2, "print"), (3, "sys.stdout.write"), (4, "tqdm.write")]


PROBE = "pinped.transcription.probe"


def _probe(source, tmp_path, monkeypatch):
    """The import graph with a module ``PROBE`` of text ``source`` added."""
    path = tmp_path / "probe.py"
    path.write_text(source)
    monkeypatch.setitem(MODULES, PROBE, (path, False))
    return import_graph()


@pytest.mark.parametrize("source, expected", [
    ("import pinped.model.kinematics", {"pinped.model", "pinped.model.kinematics"}),
    ("from ..model import kinematics", {"pinped.model", "pinped.model.kinematics"}),
    ("from . import nlp", {"pinped.transcription.nlp"}),
    ("def f():\n    from ..solvers.newton import NewtonOptions", {"pinped.solvers", "pinped.solvers.newton"}),
    ("import importlib\nM = ('pinped.cli',)\nimportlib.import_module(M[0])", {"pinped.cli"}),
    ("import importlib\nimportlib.import_module('.nlp', __package__)", {"pinped.transcription.nlp"}),
])
def test_the_walker_sees_imports(source, expected, tmp_path, monkeypatch):
    """The walker finds module-level, function-level and importlib imports and the packages they
    load (its own packages, pinped and pinped.transcription, left out)."""
    graph, _, _ = _probe(source, tmp_path, monkeypatch)
    assert set(graph[PROBE]) == expected


def test_an_upward_edge_and_a_cycle_are_caught(tmp_path, monkeypatch):
    graph, _, private = _probe("from ..cli import main\nfrom ..solvers.newton import _x\n", tmp_path, monkeypatch)
    assert any(layer_of(d) > layer_of(PROBE) for d in graph[PROBE])
    assert private[PROBE] == [(2, "pinped.solvers.newton", "_x")]
    monkeypatch.setitem(GRAPH, PROBE, {"pinped.transcription.nlp": 1})
    monkeypatch.setitem(GRAPH, "pinped.transcription.nlp", {PROBE: 1})
    assert _cycle() is not None


def test_solvers_see_only_an_nlp():
    """The solvers import nothing of the model, the problem or the transcription: they see an NLP
    (sizes, sparsity, callbacks) only."""
    names = [name for name, _, _ in LAYERS]
    allowed = {names.index("base"), names.index("solvers")}
    bad = [f"{mod} imports {dep}" for mod, edges in GRAPH.items() if LAYERS[layer_of(mod)][0] == "solvers"
           for dep in edges if layer_of(dep) not in allowed]
    assert not bad, "\n".join(bad)


METHOD = ROOT.parent / "docs" / "method.md"


def test_method_page_shows_the_layer_table():
    """docs/method.md opens with the layers of pinped._layers, top to bottom."""
    text = METHOD.read_text()
    block = text[text.index("```\n") + 4:]
    block = block[:block.index("```")]
    shown = [line.split()[0] for line in block.splitlines() if line and not line.startswith(" ")]
    assert shown == [name for name, _, _ in reversed(LAYERS)]


def test_method_page_names_functions_that_exist():
    """Every `pinped/<file>.py` `Name[.attr]` of the equation table of docs/method.md exists."""
    import importlib
    import re

    rows = re.findall(r"^\| eq\. ([\d-]+) \|.*\| `pinped/([\w/]+)\.py` `([\w.]+)`", METHOD.read_text(), re.M)
    assert {"5-6", "7", "8", "9", "10", "11-13", "14-16", "17", "25", "26", "27-29", "30"} <= {r[0] for r in rows}
    for _, path, name in rows:
        obj = importlib.import_module("pinped." + path.replace("/", "."))
        for part in name.split("."):
            obj = getattr(obj, part)


def test_the_facade_imports_nothing_when_loaded():
    """pinped/__init__ (FACADES) loads only pinped.errors; its public names come on first use."""
    import subprocess
    import sys

    code = "import sys, pinped; print(sorted(m for m in sys.modules if m.startswith('pinped')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['pinped', 'pinped.errors']"
    assert set(GRAPH["pinped"]) <= {"pinped.errors"}
