"""Repository hygiene: `make setup` writes its build output under build/ only, and nothing it
writes is tracked, so that a set-up on a clean tree leaves `git status` clean (issue 8, 18)."""
import pathlib
import re
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("git") is None or shutil.which("make") is None
                                or not (REPO / ".git").exists(), reason="needs git and make")


def test_build_log_is_not_tracked():
    tracked = subprocess.run(["git", "ls-files", "--", "build-msgs.log", "build"], cwd=REPO,
                             capture_output=True, text=True, check=True).stdout.split()
    assert tracked == []


def test_message_build_writes_its_log_under_build():
    # what `make setup` would run to rebuild the messages (-n: print, run nothing)
    out = subprocess.run(["make", "-n", "-W", "msg_defs/CMakeLists.txt", ".venv/.stamps/msgs"],
                         cwd=REPO, capture_output=True, text=True).stdout
    targets = [t for t in re.findall(r">>?\s*([^\s&|;]+)", out) if t != "/dev/null"]
    assert targets, out
    for target in targets:
        assert target.startswith("build/"), f"make setup writes {target} outside build/"
        ignored = subprocess.run(["git", "check-ignore", "-q", target], cwd=REPO)
        assert ignored.returncode == 0, f"{target} is not ignored by git"
