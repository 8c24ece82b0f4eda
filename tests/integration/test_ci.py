""".ci/run runs the README's test command with CI=true and fails when the tests fail."""
import os
import pathlib
import re
import shutil
import subprocess

REPO = pathlib.Path(__file__).resolve().parents[2]


def readme_commands():
    text = (REPO / "README.md").read_text()
    block = re.search(r"```(?:sh|bash|shell)?\n(.*?)```", text, re.S).group(1)
    return [line.strip() for line in block.splitlines() if line.strip()]


def test_readme_gives_exactly_the_two_commands_first():
    assert readme_commands() == ["make demo", "make test"]
    assert "make test" in (REPO / ".ci" / "run").read_text()


def run_ci_with(tmp_path, recipe):
    (tmp_path / ".ci").mkdir()
    shutil.copy(REPO / ".ci" / "run", tmp_path / ".ci" / "run")
    (tmp_path / "Makefile").write_text(f"test:\n\t{recipe}\n")
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    return subprocess.run(["bash", str(tmp_path / ".ci" / "run")], capture_output=True,
                          text=True, env=env, timeout=60)


def test_ci_run_fails_when_the_tests_fail(tmp_path):
    result = run_ci_with(tmp_path, "@echo '1 passed, 1 failed'; exit 1")
    assert result.returncode != 0


def test_ci_run_passes_ci_true_and_succeeds(tmp_path):
    result = run_ci_with(tmp_path, "@echo \"CI=$$CI\"; echo '3 passed, 0 failed'")
    assert result.returncode == 0, result.stderr
    assert "CI=true" in result.stdout
