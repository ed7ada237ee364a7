"""The lessons' notebooks (lessons/notebooks/): one per lesson, stored clean, each runs from a
fresh kernel, and they use the public API (`tl_core.api`) alone."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from app.lessons import load_lessons

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "lessons" / "notebooks"
TIMEOUT_S = 180  # per notebook
ALLOWED_ROOTS = {"numpy", "plotly"} | set(sys.stdlib_module_names)
PITFALLS_NOTEBOOK = "12-pitfalls-in-your-own-loop"
PITFALLS_EXAMPLE = "examples.autoreset_pitfalls"


def notebooks() -> list[Path]:
    return sorted(NOTEBOOKS.glob("*.ipynb"))


def code_cells(path: Path) -> list[str]:
    notebook = nbformat.read(path, as_version=4)
    return [cell.source for cell in notebook.cells if cell.cell_type == "code"]


def imports_and_api_names(path: Path) -> tuple[set[str], set[str]]:
    """The modules a notebook imports ("from tl_core import api" is "tl_core.api") and the
    attributes it reads off `api`."""
    modules, names = set(), set()
    for source in code_cells(path):
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Import):
                modules |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module == "tl_core.api":
                modules.add(node.module)
                names |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                modules |= {f"{node.module}.{alias.name}" for alias in node.names}
            elif (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "api"
            ):
                names.add(node.attr)
    return modules, names


def test_there_is_one_notebook_per_lesson_named_after_it():
    found = load_lessons(ROOT / "lessons")  # a malformed lesson still needs its notebook
    lessons = sorted([lesson.path for lesson in found.lessons] + [e.path for e in found.errors])
    assert lessons, "no lessons found"
    assert [path.stem for path in notebooks()] == [path.stem for path in lessons]


@pytest.mark.parametrize("path", notebooks(), ids=lambda path: path.stem)
def test_each_notebook_is_stored_clean_and_valid(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    assert notebook.nbformat == 4
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.source[:80]


def violations(path: Path) -> list[str]:
    """What a notebook uses beyond `tl_core.api`, numpy, plotly and the standard library (and,
    in the pitfalls notebook, the example it is about)."""
    import tl_core.api

    modules, names = imports_and_api_names(path)
    found = [] if "tl_core.api" in modules else ["does not import tl_core.api"]
    extra = {PITFALLS_EXAMPLE} if path.stem == PITFALLS_NOTEBOOK else set()
    found += [
        f"imports {module}"
        for module in sorted(modules - {"tl_core.api"} - extra)
        if module.split(".")[0] not in ALLOWED_ROOTS
    ]
    found += [f"uses the private name {name}" for name in sorted(names) if name.startswith("_")]
    found += [
        f"uses {name}, which tl_core.api does not export"
        for name in sorted(names - set(tl_core.api.__all__))
        if not name.startswith("_")
    ]
    return found


@pytest.mark.parametrize("path", notebooks(), ids=lambda path: path.stem)
def test_each_notebook_imports_only_the_public_api(path):
    assert violations(path) == []


def test_the_import_check_finds_internal_modules_and_private_names(tmp_path):
    cells = [
        "from tl_core import api\nimport numpy as np\nfrom pathlib import Path",
        "from tl_core.exact import backward_induction\nimport tl_core.api.plots",
        "api._manifest_entry('x')\napi.no_such_function()\nfrom examples import cleanrl_ppo",
    ]
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    path = tmp_path / "bad.ipynb"
    nbformat.write(notebook, path)
    assert violations(path) == [
        "imports examples.cleanrl_ppo",
        "imports tl_core.api.plots",
        "imports tl_core.exact.backward_induction",
        "uses the private name _manifest_entry",
        "uses no_such_function, which tl_core.api does not export",
    ]


def test_the_pitfalls_notebook_runs_the_examples_code():
    path = NOTEBOOKS / f"{PITFALLS_NOTEBOOK}.ipynb"
    modules, _ = imports_and_api_names(path)
    assert PITFALLS_EXAMPLE in modules
    source = "\n".join(code_cells(path))
    for function in ("learn", "done_means_end_update", "next_step_update", "same_step_update"):
        assert f"pitfalls.{function}" in source
    example = (ROOT / "examples" / "autoreset_pitfalls.py").read_text()
    assert "def same_step_update" not in source and "last[ended] = " not in source
    assert "last[ended] = " in example  # the fix lives in the example, not the notebook


@pytest.mark.parametrize("path", notebooks(), ids=lambda path: path.stem)
def test_each_notebook_runs(path, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "jupyter",
            "nbconvert",
            "--to",
            "notebook",
            "--execute",
            "--output-dir",
            str(tmp_path),
            str(path.relative_to(ROOT)),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        env=env,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    executed = json.loads((tmp_path / path.name).read_text())
    cells = [cell for cell in executed["cells"] if cell["cell_type"] == "code"]
    assert all(cell["execution_count"] is not None for cell in cells)
    errors = [o for cell in cells for o in cell["outputs"] if o["output_type"] == "error"]
    assert not errors
    printed = [o for cell in cells for o in cell["outputs"] if o["output_type"] == "stream"]
    figures = [
        o
        for cell in cells
        for o in cell["outputs"]
        if "application/vnd.plotly.v1+json" in o.get("data", {})
    ]
    assert printed and figures, "a notebook prints what it computes and draws it"
