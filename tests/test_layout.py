"""The package map in talkmesh/__init__.py is true: no module imports from a package the map puts below its own."""
import ast
import re
from pathlib import Path

import talkmesh

LIBRARY = Path(talkmesh.__file__).parent


def package_order():
    """The packages in the order talkmesh/__init__.py lists them, lowest (nearest the data) first."""
    return re.findall(r"^- ``talkmesh\.(\w+)``", talkmesh.__doc__, flags=re.M)


def imported_packages(path):
    """The talkmesh packages a module imports (at any depth of the module, lazy imports included)."""
    packages = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] if node.module != "talkmesh" else [f"talkmesh.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        packages |= {name.split(".")[1] for name in names if name.startswith("talkmesh.")}
    return packages


def test_every_package_is_on_the_map_and_every_module_in_a_package():
    order = package_order()
    on_disk = {path.name for path in LIBRARY.iterdir() if path.is_dir() and (path / "__init__.py").exists()}
    assert set(order) == on_disk
    assert [path.name for path in LIBRARY.glob("*.py")] == ["__init__.py"]


def test_no_module_imports_from_a_package_below_its_own():
    order = package_order()
    rank = {package: index for index, package in enumerate(order)}
    wrong = []
    for path in sorted(LIBRARY.rglob("*.py")):
        parts = path.relative_to(LIBRARY).parts
        if len(parts) < 2:
            continue
        own = parts[0]
        for package in imported_packages(path):
            if package in rank and rank[package] > rank[own]:
                wrong.append(f"{path.relative_to(LIBRARY)} imports talkmesh.{package}")
    assert not wrong, "imports against the order of talkmesh/__init__.py: " + "; ".join(wrong)


def test_the_order_check_sees_a_wrong_import(tmp_path):
    module = tmp_path / "stray.py"
    module.write_text("def f():\n    from talkmesh.report.metrics import face_width\n")
    assert imported_packages(module) == {"report"}


def test_no_module_over_600_lines_without_a_reason_at_its_top():
    long = []
    for path in sorted(LIBRARY.rglob("*.py")):
        text = path.read_text()
        if text.count("\n") > 600 and "Why one module" not in (ast.get_docstring(ast.parse(text)) or ""):
            long.append(f"{path.relative_to(LIBRARY)} ({text.count(chr(10))} lines)")
    assert not long, "modules over 600 lines with no 'Why one module' paragraph in their docstring: " + ", ".join(long)
