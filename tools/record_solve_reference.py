"""Record the reference solutions of tests/unit/test_solve_reference.py with `hipcal solve` of
the code as it stands (run before a refactoring that must keep the solutions):

    .venv/bin/python tools/record_solve_reference.py WORKDIR

simulates the stress case into WORKDIR, runs `hipcal solve` on it and on bags/sample/raw, and
writes tests/data/reference_{sample,stress}.npz from the solution bags read back (rosbags)."""
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from helpers import reference  # noqa: E402
from hipcal_ros.bag import BagReader  # noqa: E402
from hipcal_ros.convert import to_block  # noqa: E402

HIPCAL = str(pathlib.Path(sys.executable).parent / "hipcal")


def solved(raw, out, params=None):
    cmd = [HIPCAL, "solve", str(raw), "--out", str(out), "--quiet"]
    if params:
        cmd += ["--params", str(params)]
    subprocess.run(cmd, check=True)
    return [(m.topic, to_block(msg)) for m, msg in BagReader(out).decoded(list(reference.TOPICS))]


def main(work: pathlib.Path) -> None:
    work.mkdir(parents=True, exist_ok=True)
    stress = work / "stress"
    if not (stress / "raw").exists():
        subprocess.run([HIPCAL, "simulate", "--days", str(reference.STRESS_DAYS), "--seed",
                        str(reference.STRESS_SEED), "--scenario",
                        str(reference.STRESS_SCENARIO), "--out", str(stress), "--quiet"],
                       check=True)
    for name, raw, params in (("sample", reference.SAMPLE_RAW, None),
                              ("stress", stress / "raw", reference.STRESS_PARAMS)):
        out = solved(raw, work / f"solved_{name}", params)
        reference.save(reference.DATA / f"reference_{name}.npz", out, reference.TOPICS)
        counts = {t: sum(1 for x, _ in out if x == t) for t in reference.TOPICS}
        print(name, counts)


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]))
