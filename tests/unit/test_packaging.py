"""Layout rules: every package is shipped, imports go one way, no top-level name squatting."""

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
PACKAGE_DIR = PYPROJECT["tool"]["setuptools"]["package-dir"]


def _import_name(folder: Path) -> str | None:
    rel = folder.relative_to(REPO).as_posix()
    for name, src in sorted(PACKAGE_DIR.items(), key=lambda kv: -len(kv[1])):
        if rel == src or rel.startswith(src + "/"):
            return name + rel[len(src):].replace("/", ".")
    return None


def test_every_package_folder_is_listed_in_pyproject():
    found = set()
    for init in REPO.rglob("__init__.py"):
        folder = init.parent
        if any(part.startswith(".") or part in ("tests", "build") for part in folder.relative_to(REPO).parts):
            continue
        name = _import_name(folder)
        if name:
            found.add(name)
    assert found == set(PYPROJECT["tool"]["setuptools"]["packages"])


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_services_never_import_each_other_nor_the_layers_above():
    services = [p.name for p in (REPO / "services").iterdir() if (p / "__init__.py").exists()]
    above = ("giveway.sim", "giveway.launcher", "giveway.bench", "giveway.testing", "giveway.cli")
    for svc in services:
        for path in (REPO / "services" / svc).rglob("*.py"):
            for name in _imports(path):
                for other in services:
                    assert not (other != svc and name.startswith(f"giveway.services.{other}")), f"{path} imports {name}"
                assert not name.startswith(above), f"{path} imports {name}"


def test_schemas_and_runtime_depend_on_no_service():
    for folder in (REPO / "schemas", REPO / "giveway" / "runtime"):
        for path in folder.rglob("*.py"):
            for name in _imports(path):
                assert not name.startswith(("giveway.services", "giveway.sim", "giveway.launcher")), f"{path}: {name}"
    for path in (REPO / "schemas").rglob("*.py"):
        assert not any(n.startswith("giveway.runtime") for n in _imports(path)), path


def test_no_top_level_schemas_or_services_module(tmp_path):
    code = (
        "import importlib.util as u; import giveway.schemas, giveway.services;"
        "print(u.find_spec('schemas') is None and u.find_spec('services') is None)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_no_key_expression_literals_in_services():
    for path in (REPO / "services").rglob("*.py"):
        text = path.read_text()
        assert "giveway/" not in text.replace("giveway.", ""), f"{path} spells a key expression; use KeySpace"
