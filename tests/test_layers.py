"""The layer contract (pyproject.toml, import-linter): data flows one way, and an import
that reaches back breaks the suite."""

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LINT_IMPORTS = str(Path(sys.executable).parent / "lint-imports")


def _lint(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([LINT_IMPORTS, "--no-cache"], cwd=folder, capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(folder), "PATH": str(Path(sys.executable).parent)})


def test_the_project_keeps_its_layers():
    run = _lint(ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "5 kept, 0 broken" in run.stdout


def _copy(folder: Path) -> None:
    for name in ("lfd", "verify", "workcell", "models"):
        shutil.copytree(ROOT / name, folder / name, ignore=shutil.ignore_patterns("__pycache__", "*.urdf", "*.obj"))
    shutil.copy(ROOT / "pyproject.toml", folder)


def test_a_back_import_from_verify_into_lfd_is_caught(tmp_path):
    _copy(tmp_path)
    plan = tmp_path / "verify" / "plan.py"
    plan.write_text(plan.read_text().replace("from verify.collision import CellChecker",
                                             "from lfd.online import OnlinePhase  # reaching back\n"
                                             "from verify.collision import CellChecker"))
    run = _lint(tmp_path)
    assert run.returncode == 1, run.stdout
    assert "packages: lfd over verify over workcell over models BROKEN" in run.stdout
    assert "verify.plan -> lfd.online" in run.stdout


def test_a_front_end_reaching_into_verify_past_the_run_layer_is_caught(tmp_path):
    _copy(tmp_path)
    run_py = tmp_path / "lfd" / "station" / "run.py"
    run_py.write_text(run_py.read_text().replace("import numpy as np\n",
                                                 "import numpy as np\n\nfrom verify.plan_files import now  # past it\n"))
    run = _lint(tmp_path)
    assert run.returncode == 1, run.stdout
    assert "lfd.station is not allowed to import verify" in run.stdout
    assert "lfd.station.run -> verify.plan_files" in run.stdout


RUFF = str(Path(sys.executable).parent / "ruff")


def _ruff(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([RUFF, "check", "--no-cache", "--output-format", "concise", "."], cwd=folder,
                          capture_output=True, text=True, timeout=300)


def test_the_code_passes_the_linter():
    run = _ruff(ROOT)
    assert run.returncode == 0, run.stdout + run.stderr


def test_an_undefined_name_is_caught_by_the_linter(tmp_path):
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    (tmp_path / "broken.py").write_text("def place(part):\n    return prat.pose\n")
    run = _ruff(tmp_path)
    assert run.returncode == 1, run.stdout
    assert "broken.py:2:12: F821 Undefined name `prat`" in run.stdout


def _mypy(folder: Path, *files: str, mypy_path: Path | None = None) -> subprocess.CompletedProcess:
    """mypy run in ``folder`` (on ``files``, else the configured ones); ``mypy_path``: where
    it finds the project's packages, when not in ``folder``."""
    env = dict(os.environ, PYTHONPATH=str(folder))
    if mypy_path is not None:
        env["MYPYPATH"] = str(mypy_path)
    return subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", os.devnull, *files],
                          cwd=folder, capture_output=True, text=True, timeout=600, env=env)


def test_the_code_passes_the_type_checker():
    run = _mypy(ROOT)
    assert run.returncode == 0, run.stdout[-5000:] + run.stderr[-2000:]
    assert "Success: no issues found" in run.stdout


def test_a_wrong_type_is_caught_by_the_type_checker(tmp_path):
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    (tmp_path / "broken.py").write_text("def clearance_mm(metres: float) -> float:\n    return f'{metres} m'\n")
    run = _mypy(tmp_path, "broken.py")
    assert run.returncode == 1, run.stdout
    assert 'broken.py:2: error: Incompatible return value type (got "str", expected "float")' in run.stdout


MAX_POSITIONAL = 5
# What a plain record's dataclass may have besides its fields (and properties).
_RECORD_METHODS = {"to_dict", "from_dict", "__post_init__"}


def _dataclass_positional(node: ast.ClassDef) -> int | None:
    """How many fields the dataclass ``node`` takes positionally; None for another class
    or a plain record (no methods but :data:`_RECORD_METHODS` and properties)."""
    decorators = [d for d in node.decorator_list if ast.unparse(d.func if isinstance(d, ast.Call) else d) == "dataclass"]
    if not decorators:
        return None
    methods = [s for s in node.body if isinstance(s, ast.FunctionDef) and s.name not in _RECORD_METHODS
               and not any(ast.unparse(d) in ("property", "cached_property") for d in s.decorator_list)]
    if not methods:
        return None
    if isinstance(decorators[0], ast.Call) and any(k.arg == "kw_only" for k in decorators[0].keywords):
        return 0
    count = 0
    for statement in node.body:
        if isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name):
            annotation = ast.unparse(statement.annotation)
            if annotation == "KW_ONLY":
                break
            init = not (isinstance(statement.value, ast.Call) and any(
                k.arg == "init" and ast.unparse(k.value) == "False" for k in statement.value.keywords))
            count += init and not annotation.startswith("ClassVar")
    return count


def _positional_overflow(folder: Path) -> list[str]:
    """``module:function`` of every function in lfd, verify and workcell under ``folder``
    that takes more than MAX_POSITIONAL parameters positionally (``self`` and ``cls`` not
    counted), and ``module:Class`` of every dataclass that is more than a plain record and
    takes more fields than that positionally: past the first few they are keyword-only."""
    found = []
    for package in ("lfd", "verify", "workcell"):
        for path in sorted((folder / package).rglob("*.py")):
            module = ".".join(path.relative_to(folder).with_suffix("").parts)
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    positional = [a.arg for a in node.args.posonlyargs + node.args.args]
                    if positional[:1] in (["self"], ["cls"]):
                        positional = positional[1:]
                    if len(positional) > MAX_POSITIONAL:
                        found.append(f"{module}:{node.name}")
                elif isinstance(node, ast.ClassDef) and (_dataclass_positional(node) or 0) > MAX_POSITIONAL:
                    found.append(f"{module}:{node.name}")
    return found


def test_no_function_takes_more_than_five_positional_parameters():
    assert _positional_overflow(ROOT) == []


def test_a_function_of_six_positional_parameters_is_caught(tmp_path):
    (tmp_path / "workcell").mkdir()
    (tmp_path / "workcell" / "placing.py").write_text(
        "from dataclasses import KW_ONLY, dataclass\n\n\n"
        "class Placer:\n"
        "    def place(self, part, x, y, z, yaw, *, speed=1.0):\n"
        "        return part\n\n\n"
        "def place(part, x, y, z, yaw, speed=1.0):\n"
        "    return part\n\n\n"
        "@dataclass\n"
        "class Record:\n"
        "    a: int\n    b: int\n    c: int\n    d: int\n    e: int\n    f: int\n\n\n"
        "@dataclass(frozen=True)\n"
        "class Placement:\n"
        "    part: str\n    x: float\n    y: float\n    z: float\n    yaw: float\n    speed: float\n\n"
        "    def moved(self, dx: float) -> 'Placement':\n"
        "        return self\n\n\n"
        "@dataclass\n"
        "class Move:\n"
        "    part: str\n    _: KW_ONLY\n    x: float\n    y: float\n    z: float\n    yaw: float\n    speed: float\n\n"
        "    def moved(self, dx: float) -> 'Move':\n"
        "        return self\n")
    assert _positional_overflow(tmp_path) == ["workcell.placing:place", "workcell.placing:Placement"]


def test_a_kind_compared_with_a_misspelled_literal_is_caught_by_the_type_checker(tmp_path):
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    (tmp_path / "broken.py").write_text("from verify.verification import Violation\n\n\n"
                                        "def is_collision(violation: Violation) -> bool:\n"
                                        "    return violation.kind == 'colision'\n")
    run = _mypy(tmp_path, "broken.py", mypy_path=ROOT)
    assert run.returncode == 1, run.stdout
    assert "broken.py:5: error: Non-overlapping equality check" in run.stdout
    assert "right operand type: \"Literal['colision']\"" in run.stdout
