"""`hipcal simulate --workers 2` (the attitude in a process of its own, sim.pipeline) writes
exactly the sequential run's bag and truth, and `--chunk-days` splits the bag into files that
hold the same messages (issue 24.3)."""
import numpy as np
from rosbags.highlevel import AnyReader

from hipcal_ros.sim.run import simulate

#: hour-long chunks (several hand-overs of the attitude state and of held-back messages), a
#: ground update of the on-board attitude beyond the margin (recoveries: state the worker
#: hands back at the end) and an impulsive hit inside a chunk (the worker must draw and apply
#: the same hits: they step the rates the telemetry and firings follow)
OVERRIDES = {"chunk_s": 3600.0, "thrusters": {"attitude_updates": [
    {"day_offset": 0.15, "offset_arcmin": [0.0, 14.0, 0.0], "drift_hours": 3.0}]},
    "impulsive_hits": {"forced": [{"day_offset": 0.07, "jump_arcsec_s": [1.0, -0.5, 0.3]}]}}


def messages(bag):
    """(topic, log time, CDR bytes) of every message, as rosbags reads the bag."""
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_attitude_worker_gives_the_sequential_bytes(tmp_path):
    days = 0.25
    simulate(tmp_path / "seq", days, 5, overrides=OVERRIDES, progress=False)
    summary = simulate(tmp_path / "par", days, 5, overrides=OVERRIDES, progress=False, workers=2)
    simulate(tmp_path / "split", days, 5, overrides=OVERRIDES, progress=False, workers=2,
             chunk_days=0.1)
    seq, par = tmp_path / "seq", tmp_path / "par"
    assert (seq / "raw" / "raw_0.mcap").read_bytes() == (par / "raw" / "raw_0.mcap").read_bytes()
    assert len(list((tmp_path / "split" / "raw").glob("*.mcap"))) == 3
    whole = messages(seq / "raw")
    assert len(whole) > 100 and messages(tmp_path / "split" / "raw") == whole
    assert summary["firings"] > 0
    events = (par / "truth" / "events.csv").read_text()
    assert "recovery" in events     # the worker's recoveries reached the truth
    hits = (par / "truth" / "hits.csv").read_text().splitlines()
    assert len(hits) == 2 and hits[1].startswith("forced,")   # and the hit it applied
    files = sorted(p.relative_to(seq / "truth") for p in (seq / "truth").rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(par / "truth") for p in (par / "truth").rglob("*")
                           if p.is_file())
    chunks = [f for f in files if f.suffix == ".npz"]
    assert len(chunks) >= 6
    for rel in files:
        if rel.suffix != ".npz":    # (a zip member holds its write time)
            assert (seq / "truth" / rel).read_bytes() == (par / "truth" / rel).read_bytes(), rel
            continue
        a, b = np.load(seq / "truth" / rel), np.load(par / "truth" / rel)
        assert list(a.keys()) == list(b.keys())
        for key in a.keys():
            assert a[key].dtype == b[key].dtype and a[key].tobytes() == b[key].tobytes(), (rel, key)
