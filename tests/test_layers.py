"""The import layers of the package, checked by parsing every module.

Floors, lowest first: ``jit`` (0), ``physics`` (1), ``solvers`` (2), ``io`` and
``post`` (3, one floor), ``pipeline`` (4), ``cli`` and ``__main__`` (5). The
facade ``moldfiber/__init__.py`` may import anything; nothing inside the
package may import the facade. The rules, applied to module-level and
function-level imports alike:

- no import runs upward (a lower floor importing a higher one);
- no import cycle between modules;
- no private name (a leading underscore, module or attribute) is imported
  from another package (each sub-package is its own package);
- physics neither imports file-I/O modules nor calls ``open``;
- no module calls ``matplotlib.use`` or imports ``matplotlib.pyplot``.

The checker works on any package folder, so the tests at the bottom build a
small fake package with one violation of each rule and show that each fires.
"""

import ast
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "moldfiber"

#: Floor of each top-level module or sub-package of the package.
FLOORS = {
    "jit": 0, "version": 0, "physics": 1, "solvers": 2, "io": 3, "post": 3,
    "pipeline": 4, "cli": 5, "__main__": 5,
}

#: Modules physics must not import: reading or writing files is not physics.
FILE_IO = {"io", "pathlib", "tomllib", "tomli", "json", "csv", "pickle", "shutil", "os"}

#: Known violations that other branches are fixing. Each entry is
#: (importing file, imported module, name or None); a matching violation is
#: reported as a warning instead of a failure. Empty this list once those
#: branches are merged.
#: known violations tolerated while they are being fixed (empty: none)
ALLOWED: set = set()


@dataclass(frozen=True)
class Import:
    """One resolved import inside the package."""

    #: Importing module (dotted name).
    source: str
    #: Imported module (dotted name, the longest existing module).
    target: str
    #: Imported attribute, or None for a module.
    name: str | None
    #: Where: ``relative/path.py:line``.
    where: str


def _modules(root):
    """Dotted module name -> file, for every ``.py`` file under ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _package_of(module, modules):
    """The package a module belongs to (a package belongs to itself)."""
    if modules[module].name == "__init__.py":
        return module
    return module.rpartition(".")[0]


def _longest_module(dotted, modules):
    """The longest prefix of ``dotted`` that is a module, or None."""
    parts = dotted.split(".")
    while parts:
        name = ".".join(parts)
        if name in modules:
            return name
        parts.pop()
    return None


def _imports(module, path, root, modules):
    """Every package-internal import of one module, with the parsed tree."""
    top = root.name
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(root).as_posix()
    found = []
    for node in ast.walk(tree):
        where = f"{rel}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == top:
                    target = _longest_module(alias.name, modules)
                    found.append(Import(module, target, None, where))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                package = _package_of(module, modules).split(".")
                base = package[: len(package) - node.level + 1]
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != top:
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:
                    found.append(Import(module, sub, None, where))
                else:
                    target = _longest_module(base, modules)
                    found.append(Import(module, target, alias.name, where))
    return found, tree


def _floor(module, top):
    parts = module.split(".")
    if len(parts) == 1:
        return None  # the facade
    return FLOORS.get(parts[1], -1)


def _private(part):
    return part.startswith("_") and not (part.startswith("__") and part.endswith("__"))


def _cycles(edges):
    """Strongly connected components with more than one module (Tarjan)."""
    graph = {}
    for imp in edges:
        graph.setdefault(imp.source, set()).add(imp.target)
    index, low, stack, on_stack, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return comps


def _uses_pyplot_or_use(tree):
    """Lines that import matplotlib.pyplot or call matplotlib.use."""
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            if any(a.name.startswith("matplotlib.pyplot") for a in node.names):
                lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            if node.module.startswith("matplotlib.pyplot"):
                lines.append(node.lineno)
            elif node.module == "matplotlib" and any(
                a.name in ("pyplot", "use") for a in node.names
            ):
                lines.append(node.lineno)
        elif isinstance(node, ast.Call):
            f = node.func
            if (
                isinstance(f, ast.Attribute) and f.attr == "use"
                and isinstance(f.value, ast.Name) and f.value.id in ("matplotlib", "mpl")
            ):
                lines.append(node.lineno)
    return lines


def _file_io(tree):
    """(line, what) of every file-I/O import or ``open`` call."""
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            hits += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] in FILE_IO]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            if node.module.split(".")[0] in FILE_IO:
                hits.append((node.lineno, node.module))
        elif isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Name) and f.id == "open") or (
                isinstance(f, ast.Attribute) and f.attr in ("open", "read_text", "read_bytes")
            ):
                hits.append((node.lineno, "open(...)"))
    return hits


def check_package(root, allowed=frozenset()):
    """Every layer violation of the package folder ``root``.

    Returns
    -------
    (list of str, list of str)
        The violations, one line each with ``file:line``, and the allowed
        ones (entries of ``allowed``) that were found.
    """
    root = Path(root)
    top = root.name
    modules = _modules(root)
    problems, tolerated = [], []

    def report(text, key):
        (tolerated if key in allowed else problems).append(text)

    edges = []
    for module, path in modules.items():
        imports, tree = _imports(module, path, root, modules)
        edges += imports
        rel = path.relative_to(root).as_posix()
        src_floor = _floor(module, top)
        if src_floor == -1:
            problems.append(f"{rel}: module has no floor (add it to FLOORS)")
        for imp in imports:
            tgt_floor = _floor(imp.target, top)
            if imp.target == top and src_floor is not None:
                report(f"{imp.where}: imports the facade {top!r}", (rel, imp.target, imp.name))
            elif src_floor is not None and tgt_floor is not None and tgt_floor > src_floor:
                report(
                    f"{imp.where}: upward import of {imp.target} (floor {tgt_floor}) "
                    f"from floor {src_floor}",
                    (rel, imp.target, None),
                )
            if _package_of(imp.target, modules) != _package_of(module, modules):
                inner = imp.target.split(".")[1:]
                if any(_private(p) for p in inner) or (imp.name and _private(imp.name)):
                    what = f"{imp.target}.{imp.name}" if imp.name else imp.target
                    report(
                        f"{imp.where}: private {what} imported from another package",
                        (rel, imp.target, imp.name),
                    )
        if src_floor == FLOORS["physics"]:
            for line, what in _file_io(tree):
                problems.append(f"{rel}:{line}: physics uses file I/O ({what})")
        for line in _uses_pyplot_or_use(tree):
            report(
                f"{rel}:{line}: matplotlib.use or pyplot (use Figure + FigureCanvasAgg)",
                (rel, "matplotlib", None),
            )

    for comp in _cycles(edges):
        inside = [e for e in edges if e.source in comp and e.target in comp]
        listed = ", ".join(f"{e.where} -> {e.target}" for e in inside)
        problems.append(f"import cycle between {sorted(comp)}: {listed}")
    return list(dict.fromkeys(problems)), list(dict.fromkeys(tolerated))


def test_layers_of_the_package():
    problems, tolerated = check_package(ROOT, ALLOWED)
    if tolerated:
        warnings.warn("known layer violations (allowlisted): " + "; ".join(tolerated))
    assert not problems, "layer violations:\n" + "\n".join(problems)


# --- the checker itself -----------------------------------------------------

def _fake(tmp_path, files):
    root = tmp_path / "pkg"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    for folder in {p for p in root.rglob("*") if p.is_dir()} | {root}:
        (folder / "__init__.py").touch()
    return root


CLEAN = {
    "jit.py": "X = 1\n",
    "physics/a.py": "from pkg.jit import X\nimport numpy\n",
    "solvers/s.py": "from pkg.physics import a\nfrom ..physics.a import X\n",
    "io/w.py": "from pkg.solvers.s import a\n",
    "post/p.py": "from pkg.io import w\n",
    "pipeline/run.py": "def f():\n    from pkg.post.p import w\n",
}


def test_checker_passes_a_clean_fake_package(tmp_path):
    assert check_package(_fake(tmp_path, CLEAN)) == ([], [])


@pytest.mark.parametrize(
    "files, message",
    [
        ({"physics/b.py": "def f():\n    from pkg.solvers import s\n"}, "physics/b.py:2: upward"),
        ({"solvers/t.py": "from ..pipeline import run\n"}, "solvers/t.py:1: upward"),
        ({"io/v.py": "import pkg\n"}, "io/v.py:1: imports the facade"),
        (
            {"solvers/x.py": "from . import y\n", "solvers/y.py": "def f():\n    from .x import Z\n"},
            "import cycle between ['pkg.solvers.x', 'pkg.solvers.y']",
        ),
        (
            {"solvers/d/m.py": "X = 1\n", "solvers/e.py": "from .d.m import _X\n"},
            "solvers/e.py:1: private pkg.solvers.d.m._X",
        ),
        (
            {"solvers/d/_k.py": "X = 1\n", "pipeline/q.py": "from pkg.solvers.d import _k\n"},
            "pipeline/q.py:1: private pkg.solvers.d._k",
        ),
        ({"physics/c.py": "import tomllib\n"}, "physics/c.py:1: physics uses file I/O (tomllib)"),
        ({"physics/c.py": "from pathlib import Path\n"}, "physics/c.py:1: physics uses file I/O"),
        ({"physics/c.py": "def f(p):\n    return open(p)\n"}, "physics/c.py:2: physics uses file I/O"),
        ({"post/m.py": "import matplotlib\nmatplotlib.use('Agg')\n"}, "post/m.py:2: matplotlib"),
        ({"post/m.py": "import matplotlib.pyplot as plt\n"}, "post/m.py:1: matplotlib"),
        ({"post/m.py": "from matplotlib import pyplot\n"}, "post/m.py:1: matplotlib"),
        ({"extra.py": "X = 1\n"}, "extra.py: module has no floor"),
    ],
)
def test_checker_finds_each_rule(tmp_path, files, message):
    problems, _ = check_package(_fake(tmp_path, {**CLEAN, **files}))
    assert any(message in p for p in problems), problems


def test_checker_allows_same_package_private_names_and_allowlisted_pairs(tmp_path):
    files = {
        **CLEAN,
        "solvers/d/m.py": "_X = 1\n",
        "solvers/d/n.py": "from .m import _X\n",
        "solvers/e.py": "from pkg.solvers.d.m import _X\nfrom pkg.io import w\n",
    }
    allowed = {("solvers/e.py", "pkg.solvers.d.m", "_X"), ("solvers/e.py", "pkg.io.w", None)}
    problems, tolerated = check_package(_fake(tmp_path, files), allowed)
    assert problems == []
    assert len(tolerated) == 2
