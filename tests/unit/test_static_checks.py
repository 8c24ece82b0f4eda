"""Static checks as tests (as ros2/demos runs test_mypy.py): ruff (pyflakes, import order,
bugbear, complexity) on the whole package and its tests, mypy on the whole package with the
bodies of untyped functions checked, both configured in pyproject.toml (with the modules and
rules still left out, each with its reason). `make lint` runs the same."""
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(sys.executable).parent


def test_ruff_finds_nothing():
    result = subprocess.run([str(BIN / "ruff"), "check", "hipcal_ros", "tests", "bench", "tools"],
                            cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_finds_nothing_in_the_package():
    result = subprocess.run([str(BIN / "mypy")], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
