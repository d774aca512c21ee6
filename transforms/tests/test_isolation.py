"""torchrl-fd stands alone: it imports only torch, tensordict and torchrl, and its README runs."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import torchrl_fd

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = None

needs_tomllib = pytest.mark.skipif(tomllib is None, reason="tomllib needs Python >= 3.11")

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
SOURCE_DIR = Path(torchrl_fd.__file__).resolve().parent  # the package imported: the installed wheel in make test-wheel
FORBIDDEN = ("uav_rl", "hydra", "omegaconf", "wandb")
ALLOWED_THIRD_PARTY = {"torch", "tensordict", "torchrl"}


def run_python(code: str) -> subprocess.CompletedProcess:
    # A fresh interpreter, started outside the project root, so nothing imported by pytest or a
    # conftest leaks into sys.modules.
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=PACKAGE_ROOT / "tests"
    )


def test_import_pulls_in_no_project_or_experiment_tooling():
    code = (
        "import json, sys\n"
        "import torchrl_fd\n"
        "torchrl_fd.FrequencyDecompositionReturn, torchrl_fd.FrequencyDecomposition\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r})))\n"
    )
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def test_sources_import_only_torch_tensordict_torchrl():
    stdlib = sys.stdlib_module_names
    imported = set()
    for path in SOURCE_DIR.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                imported.add(node.module.split(".")[0])
    third_party = imported - set(stdlib) - {"torchrl_fd", "__future__"}
    assert third_party == ALLOWED_THIRD_PARTY


@needs_tomllib
def test_declared_dependencies_are_torch_tensordict_torchrl():
    project = tomllib.loads((PACKAGE_ROOT / "pyproject.toml").read_text())["project"]
    names = {re.split(r"[<>=!~ \[]", requirement, maxsplit=1)[0] for requirement in project["dependencies"]}
    assert names == ALLOWED_THIRD_PARTY
    assert project["name"] == "torchrl-fd"


@needs_tomllib
def test_public_api():
    assert set(torchrl_fd.__all__) == {
        "CRITIC_MODES",
        "WEIGHT_SCHEMES",
        "frequency_decompose",
        "frequency_recompose",
        "segment_weights",
        "decomposition_capacity",
        "saturation_fraction",
        "FrequencyDecomposition",
        "FrequencyDecompositionReturn",
        "__version__",
    }
    assert (
        torchrl_fd.__version__
        == tomllib.loads((PACKAGE_ROOT / "pyproject.toml").read_text())["project"]["version"]
    )


def test_readme_example_runs():
    readme = (PACKAGE_ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.DOTALL)
    assert len(blocks) == 1, "the README should hold exactly one runnable python block"
    # torchrl 0.15's Collector warns about InitTracker for any policy (a FutureWarning unrelated to
    # this package); everything else must run cleanly.
    code = (
        "import warnings\n"
        "warnings.simplefilter('error')\n"
        "warnings.filterwarnings('ignore', category=FutureWarning, message='.*InitTracker.*')\n"
        "warnings.filterwarnings('ignore', category=DeprecationWarning)\n"
        + blocks[0]
        + "\nimport sys, json\n"
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r})))\n"
    )
    result = run_python(code)
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []
