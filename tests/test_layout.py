"""The package's rooms import downward only: errors, storage, the book, fast, lab, pictures."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "oneshot"
ORDER = ("errors", "storage", "book", "fast", "lab", "pictures")
"""The rooms from the bottom up; a module may import from its own room or one below."""
ENTRY_POINTS = {"oneshot", "oneshot.__main__"}
"""The package itself (``results_dir``) and ``python -m oneshot`` stand above every room."""


def room(module: str) -> str:
    parts = module.split(".")
    if module == "oneshot.errors":
        return "errors"
    return parts[1] if len(parts) > 1 and parts[1] in ORDER else "book"


def imports() -> list[tuple[str, str]]:
    edges = []
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("oneshot"):
                names = ([f"oneshot.{alias.name}" for alias in node.names]
                         if node.module == "oneshot" else [node.module])
                edges += [(module, name) for name in names]
            elif isinstance(node, ast.Import):
                edges += [(module, alias.name) for alias in node.names
                          if alias.name.startswith("oneshot.")]
    return edges


def test_every_import_runs_down_the_rooms():
    upward = [f"{a} -> {b}" for a, b in imports() if a not in ENTRY_POINTS
              and ORDER.index(room(b)) > ORDER.index(room(a))]
    assert not upward, upward


def test_every_room_is_a_package_with_a_map():
    for name in ORDER:
        if name not in ("errors", "book"):
            doc = ast.get_docstring(ast.parse((PACKAGE / name / "__init__.py").read_text()))
            modules = sorted(p.stem for p in (PACKAGE / name).glob("[!_]*.py"))
            assert doc and all(f"``{m}``" in doc for m in modules), (name, modules)
