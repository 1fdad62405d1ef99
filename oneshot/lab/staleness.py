"""Which committed results the code has moved past since they were made.

A result is current when the commit it was made at is an ancestor of the code
as it stands and no file it depends on runs other code now; a change to a
file's prose (docstrings, comments) leaves it current.  The files a result
depends on are those of its task's import closure inside ``oneshot``: the
module named by the unit record's ``task`` (or, for a benchmark report, the
module that writes it), every ``oneshot`` module it imports at any depth, the
``__init__.py`` of each package on the way, and the C sources beside them that
they name (``oneshot.fast.native`` builds ``gan_update.c``).  Imports inside
functions count too: the walk reads the source, it does not run it.

A record whose task no longer exists at the name it gives is stale by that
alone.  The shipped experts and demonstrations are not code: a unit names their
digests in its settings, and its key changes with them.
"""

import ast
import re
import subprocess
from dataclasses import dataclass, replace
from pathlib import Path

from oneshot.errors import OneshotError
from oneshot.storage.reading import open_regular, parse_json

PACKAGE = Path(__file__).resolve().parents[1]
"""The ``oneshot`` package's folder.

:meta hide-value:
"""
ROOT = PACKAGE.parent
"""The checkout: the folder git runs in.

:meta hide-value:
"""
BENCH_MODULES = {"gan": "oneshot.lab.bench_gan", "trpo": "oneshot.lab.bench",
                 "trpo-fast": "oneshot.lab.bench", "trpo-reference": "oneshot.lab.bench"}
"""Per benchmark report's ``benchmark`` field, the module that writes it."""
MAX_RESULT_BYTES = 2**26
"""The largest results file read: the reproduction's summary is about 1.5 MB."""
COMMIT = re.compile("[0-9a-f]{40}")
"""A commit as a record gives it; anything else never reaches git's command line."""


@dataclass(frozen=True)
class Staleness:
    """Why one committed result is not current; an empty ``changed`` and no ``reason`` is
    current."""

    path: Path
    commit: str
    changed: tuple[str, ...] = ()
    """The files of its closure that differ between its commit and the code as it stands."""
    reason: str = ""
    """Why it is stale when no file says so: a missing task, a commit outside the history."""

    @property
    def current(self) -> bool:
        return not self.changed and not self.reason


def module_file(module: str) -> Path | None:
    """The source of ``module`` (``oneshot.x.y``), or None when the package has no such module."""
    parts = module.split(".")
    if parts[0] != PACKAGE.name:
        return None
    base = PACKAGE.joinpath(*parts[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def task_module(name: str) -> str:
    """The dotted module a record's task name means: ``oneshot.X`` names the package's one
    module ``X`` in whichever room it sits (``oneshot.lab.sweeps.task_name``)."""
    if module_file(name) is not None:
        return name
    last = name.rpartition(".")[2]
    found = sorted(PACKAGE.rglob(f"{last}.py"))
    if len(found) != 1:
        return name  # none, or ambiguous: closure() finds no such module, and says so
    parts = found[0].relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts)


def _imported(path: Path, module: str) -> set[str]:
    """The ``oneshot`` modules ``path`` (the source of ``module``) imports, as dotted names;
    ``from package import name`` counts ``package.name`` as well, which is a module when
    ``name`` is one."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return {name for name in found if name.split(".")[0] == PACKAGE.name}


def closure(module: str) -> list[Path]:
    """Every file ``module``'s result depends on (module docstring), sorted; empty when
    ``module`` does not exist."""
    if module_file(module) is None:
        return []
    files: set[Path] = set()
    pending, seen = [module], set()
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        for depth in range(1, len(parts) + 1):  # importing a.b.c runs a and a.b first
            parent = ".".join(parts[:depth])
            path = module_file(parent)
            if path is None:
                continue
            if path not in files:
                files.add(path)
                pending.extend(_imported(path, parent))
    sources = {other for path in files for other in path.parent.iterdir()
               if other.suffix in (".c", ".h") and other.name in path.read_text()}
    return sorted(files | sources)


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)


def staleness(path: Path, module: str, commit: str) -> Staleness:
    """Whether the result in ``path``, made by ``module`` at ``commit``, is current."""
    if not COMMIT.fullmatch(commit):
        return Staleness(path, commit, reason="it records no commit")
    files = closure(module)
    if not files:
        return Staleness(path, commit, reason=f"its task's module {module} no longer exists")
    if _git("merge-base", "--is-ancestor", commit, "HEAD").returncode != 0:
        return Staleness(path, commit, reason=f"{commit[:12]} is not an ancestor of HEAD")
    names = [file.relative_to(ROOT).as_posix() for file in files]
    diff = _git("diff", "--name-only", commit, "--", *names)  # the work tree, edits included
    changed = [name for name in diff.stdout.split() if _code_differs(commit, name)]
    return Staleness(path, commit, changed=tuple(changed))


def code(source: str) -> str:
    """What of a Python source runs: its syntax tree without line numbers, comments or
    string statements (docstrings, and the strings that document a constant)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            kept = [statement for statement in body if not (
                isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant)
                and isinstance(statement.value.value, str))]
            node.body = kept or [ast.Pass()]  # type: ignore[attr-defined]
    return ast.dump(tree)


def _code_differs(commit: str, name: str) -> bool:
    """Whether the file ``name`` runs other code now than at ``commit``: any change to a C
    source, and to a Python one beyond its prose (:func:`code`)."""
    before = _git("show", f"{commit}:{name}")
    now = ROOT / name
    if before.returncode != 0 or not now.is_file():
        return True  # added or removed since
    if not name.endswith(".py"):
        return before.stdout != now.read_text()
    return code(before.stdout) != code(now.read_text())


def made_by(path: Path) -> tuple[str, str] | None:
    """The module and commit that made one committed JSON file: a unit record (its ``unit``
    names a task and a commit) or a benchmark report; None for any other file (tables,
    arguments)."""
    if path.is_symlink():
        raise OneshotError(f"{path} is a symbolic link; a committed result is a file")
    with open_regular(path, "result", MAX_RESULT_BYTES) as file:
        record = parse_json(file.read().decode("utf-8", errors="replace"), str(path))
    if not isinstance(record, dict):
        return None
    unit = record.get("unit")
    if isinstance(unit, dict) and isinstance(unit.get("task"), str):
        module, where = task_module(unit["task"].rpartition(".")[0]), unit
    elif record.get("benchmark") in BENCH_MODULES:
        module, where = BENCH_MODULES[record["benchmark"]], record
    else:
        return None
    provenance = where.get("provenance")
    commit = provenance.get("git_commit") if isinstance(provenance, dict) else None
    return module, commit if isinstance(commit, str) else str(commit)


def result_staleness(path: Path) -> Staleness | None:
    """The staleness of one committed JSON file (:func:`made_by`), None for a file no
    module made."""
    origin = made_by(path)
    return None if origin is None else staleness(path, *origin)


def stale_results(folder: Path) -> list[Staleness]:
    """Every unit record and benchmark report under ``folder`` that is not current; the
    records made by one module at one commit share one walk of its closure."""
    verdicts: dict[tuple[str, str], Staleness] = {}
    stale = []
    for path in sorted(folder.rglob("*.json")):
        origin = made_by(path)
        if origin is None:
            continue
        if origin not in verdicts:
            verdicts[origin] = staleness(path, *origin)
        if not verdicts[origin].current:
            stale.append(replace(verdicts[origin], path=path))
    return stale
