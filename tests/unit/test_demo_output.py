"""`hipcal demo --out DIR` never deletes a user's files (issue 8, item 1): a non-empty folder
that is not a previous demo output is refused in one line with exit 2; a previous demo output
loses only the demo's own entries."""
import subprocess
import sys

import pytest

from hipcal_ros.cli import DEMO_MARKER, _clear_demo_output


def test_demo_refuses_a_folder_with_other_files_and_keeps_them(tmp_path):
    out = tmp_path / "P"
    out.mkdir()
    (out / "notes.txt").write_text("x\n")
    result = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "demo", "--out", str(out),
                             "--days", "0.1"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "notes.txt" in result.stderr
    assert (out / "notes.txt").read_text() == "x\n"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_a_previous_demo_output_loses_only_its_own_entries(tmp_path):
    out = tmp_path / "demo"
    for name in ("raw", "truth", "solutions", "report"):
        (out / name).mkdir(parents=True)
        (out / name / "f").write_text("old")
    (out / DEMO_MARKER).write_text("")
    _clear_demo_output(out)
    assert sorted(p.name for p in out.iterdir()) == [DEMO_MARKER]


def test_a_demo_output_with_a_user_file_added_is_refused(tmp_path):
    out = tmp_path / "demo"
    (out / "raw").mkdir(parents=True)
    (out / "my_analysis.ipynb").write_text("{}")
    with pytest.raises(FileExistsError, match="my_analysis.ipynb"):
        _clear_demo_output(out)
    assert (out / "raw").is_dir() and (out / "my_analysis.ipynb").exists()


def test_absent_or_empty_folders_are_used_as_they_are(tmp_path):
    _clear_demo_output(tmp_path / "new")
    assert not (tmp_path / "new").exists()
    (tmp_path / "empty").mkdir()
    _clear_demo_output(tmp_path / "empty")
    file = tmp_path / "file"
    file.write_text("x")
    with pytest.raises(NotADirectoryError):
        _clear_demo_output(file)
