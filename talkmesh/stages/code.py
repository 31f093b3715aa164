"""The digest of the library code a rule runs, for its ``params:``: Snakemake reruns a job whose params changed,
so an edit of a talkmesh module reruns exactly the rules whose scripts import it (at any depth) and what follows.

Found from the source alone (``ast``), importing nothing: cheap enough for the workflow to compute at parse time.
The digest is of the code, not the text: comments, docstrings and layout do not count (:func:`code_of`).
"""
import ast
import hashlib
from functools import lru_cache
from pathlib import Path

LIBRARY = Path(__file__).resolve().parents[1]


def imported_names(path):
    """The absolute names of every module ``path`` imports, at any depth (lazy imports inside functions too).

    ``from a.b import c`` gives both ``a.b`` and ``a.b.c`` (``c`` may be a module or a name in ``a.b``); a
    relative import is resolved against the module's own package, whose dotted name is ``package``.
    """
    names = set()
    for module, level, aliases in _summary(Path(path).read_bytes())[0]:
        if module is None:  # import a, b
            names |= set(aliases)
            continue
        base = module
        if level:
            package = _module_name(path).split(".")
            package = package[:len(package) - level + (1 if Path(path).name == "__init__.py" else 0)]
            base = ".".join(part for part in (*package, base) if part)
        names.add(base)
        names |= {f"{base}.{alias}" for alias in aliases}
    return names


def module_file(name, library=LIBRARY):
    """The source file of the talkmesh module ``name`` (``talkmesh.corpus.flow``) under ``library``, or None."""
    found = _module_file(name, str(library))
    return None if found is None else Path(found)


@lru_cache(maxsize=None)
def _module_file(name, library):
    """:func:`module_file`, looked up once per process (the closures of 40 scripts ask for the same names)."""
    parts = name.split(".")
    if parts[0] != "talkmesh":
        return None
    folder = Path(library).joinpath(*parts[1:])
    for candidate in (folder / "__init__.py", folder.with_suffix(".py")):
        if candidate.is_file():
            return str(candidate)
    return None


def library_files(script, library=LIBRARY):
    """Every talkmesh source file ``script`` runs: the modules it imports, what they import, and so on, with
    the ``__init__.py`` of each package on the way (Python runs them too). Sorted paths.

    Which files a module imports is read once per process (the workflow parses afresh each run); their
    contents are read on every call of :func:`library_digest`.
    """
    return sorted(_closure(str(Path(script).resolve()), str(Path(library).resolve())) - {str(Path(script).resolve())})


def library_digest(script, library=LIBRARY):
    """A short hex digest of the code of :func:`library_files` (their paths relative to ``library`` and
    :func:`code_of`), for a rule's ``params:``."""
    digest = hashlib.sha256()
    root = Path(library).resolve()
    for path in library_files(script, library):
        digest.update(Path(path).relative_to(root).as_posix().encode() + b"\0")
        digest.update(_code_digest(Path(path).read_bytes()) + b"\0")
    return digest.hexdigest()[:16]


def code_of(source):
    """What a source file runs: its syntax tree without comments, layout or docstrings, as text.

    An edit of a comment, a docstring or the line breaks reruns nothing; any other edit changes it.

    Parameters
    ----------
    source : bytes or str
        The file's contents.
    """
    return _code_and_imports(ast.parse(source))[0]


def _code_and_imports(tree):
    """:func:`code_of` the parsed ``tree`` (its docstrings dropped in place), and its import statements as
    ``(module or None, level, names)``, in one walk."""
    imports = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports.append((None, 0, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.ImportFrom):
            imports.append((node.module or "", node.level, tuple(alias.name for alias in node.names)))
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree), tuple(imports)


@lru_cache(maxsize=None)
def _summary(source):
    """A file's imports (:func:`_code_and_imports`) and the sha256 of :func:`code_of`: each file parsed once per
    process and contents, for both."""
    code, imports = _code_and_imports(ast.parse(source))
    return imports, hashlib.sha256(code.encode()).digest()


def _code_digest(source):
    return _summary(source)[1]


@lru_cache(maxsize=None)
def _closure(path, library):
    seen, frontier = {path}, [path]
    while frontier:
        for name in _imported_names(frontier.pop()):
            parts = name.split(".")
            for depth in range(1, len(parts) + 1):  # the packages on the way run their __init__.py
                found = _module_file(".".join(parts[:depth]), library)
                if found is not None and found not in seen:
                    seen.add(found)
                    frontier.append(found)
    return frozenset(seen)


@lru_cache(maxsize=None)
def _imported_names(path):
    return frozenset(imported_names(path))


def _module_name(path):
    """The dotted name of a talkmesh source file, from its place under a folder named ``talkmesh``."""
    parts = Path(path).resolve().with_suffix("").parts
    name = parts[len(parts) - 1 - parts[::-1].index("talkmesh"):]
    return ".".join(name[:-1] if name[-1] == "__init__" else name)
