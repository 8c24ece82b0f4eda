"""How reprocess sets replay's parameters: --rate / --clock, a params file's replay section
honoured where it does not contradict the run, one line for every value set over it (no DDS)."""
import pathlib

import pytest
import yaml

from hipcal_ros import cli
from hipcal_ros.playback import Selection, parse_rate
from hipcal_ros.replay_params import format_factor
from hipcal_ros.reprocess import CONSUMER_TIMEOUT_S, plan

EPHEMERIS = "/hipparcos/orbit/ephemeris"   # what the timetag node consumes (with the time tags)
SAMPLE = pathlib.Path(__file__).resolve().parents[2] / "bags" / "sample" / "raw"


def replay_of(tmp_path, replay_section=None, **kwargs):
    """(replay's parameters as the node sees them: file first, then reprocess's, notes)."""
    params = None
    if replay_section is not None:
        params = tmp_path / "params.yaml"
        params.write_text(yaml.safe_dump({"replay": {"ros__parameters": replay_section}}))
    notes = []
    _, _, replay = plan("the/bag", tmp_path / "out", params=params, nodes=["timetag"],
                        notes=notes, **kwargs)
    # reprocess's long consumer wait first (a params file's wins), then the file, then what
    # reprocess must set
    merged = {"consumer_timeout": CONSUMER_TIMEOUT_S, **(replay_section or {})}
    assert replay.parameters[:-1] == ([{"consumer_timeout": CONSUMER_TIMEOUT_S}]
                                      + ([str(params)] if params else []))
    merged.update(replay.parameters[-1])
    return merged, notes


def test_the_default_is_afap_and_says_nothing(tmp_path):
    got, notes = replay_of(tmp_path)
    assert got["rate"] == "afap" and "clock" not in got and notes == []
    assert got["bag"] == "the/bag" and got["expect_consumers"] == ["/timetag"]


def test_the_params_file_rate_and_clock_are_honoured_not_overridden_to_afap(tmp_path):
    got, notes = replay_of(tmp_path, {"rate": "200", "clock": 20.0, "playback_duration": 3600.0})
    assert parse_rate(got["rate"]) == 200.0 and got["clock"] == 20.0
    assert got["playback_duration"] == 3600.0 and notes == []


def test_the_command_line_rate_wins_with_one_line_when_it_differs(tmp_path):
    got, notes = replay_of(tmp_path, {"rate": 200}, rate="5000", clock_hz=10.0)
    assert parse_rate(got["rate"]) == 5000.0 and got["clock"] == 10.0
    assert len(notes) == 1 and "rate: 5000 (--rate) instead of" in notes[0] and "200" in notes[0]
    _, same = replay_of(tmp_path, {"rate": "200"}, rate="200.0")
    assert same == []
    got, notes = replay_of(tmp_path, {"rate": 200}, rate="afap")
    assert got["rate"] == "afap" and len(notes) == 1


def test_what_reprocess_must_set_wins_and_says_why(tmp_path):
    got, notes = replay_of(tmp_path, {"bag": "elsewhere", "expect_consumers": ["/x"],
                                      "exit_when_done": False, "loop": True, "window": 64})
    assert (got["bag"], got["expect_consumers"], got["exit_when_done"], got["loop"]) == (
        "the/bag", ["/timetag"], True, False)
    assert got["window"] == 64   # no contradiction: honoured, no line
    assert len(notes) == 4
    for key, why in (("bag", "command line"), ("expect_consumers", "nodes this run starts"),
                     ("exit_when_done", "ends"), ("loop", "never ends")):
        line = next(n for n in notes if n.startswith(f"replay {key}:"))
        assert why in line
    # the file saying what reprocess sets anyway is no contradiction
    _, notes = replay_of(tmp_path, {"bag": "the/bag", "exit_when_done": True, "loop": False})
    assert notes == []


def test_a_topic_selection_that_starves_a_node_gets_its_topics_back(tmp_path):
    got, notes = replay_of(tmp_path, {"exclude_regex": "^/hipparcos/|^/diagnostics$"})
    selection = Selection([t for t in got.get("topics", [""]) if t], got.get("regex", ""),
                          got["exclude_regex"])
    # only what a node of the run consumes comes back; the rest of the file's choice stays
    assert selection(EPHEMERIS) and not selection("/diagnostics")
    assert not selection("/hipparcos/tm/gyro")
    assert len(notes) == 1 and EPHEMERIS in notes[0]
    got, notes = replay_of(tmp_path, {"topics": ["/somewhere/else"]})
    assert EPHEMERIS in got["topics"] and "/somewhere/else" in got["topics"] and len(notes) == 1
    got, notes = replay_of(tmp_path, {"regex": "^/hipparcos/"})
    assert "topics" not in got and notes == []   # it already plays what timetag needs


def test_a_bad_rate_stops_the_run_before_anything_starts(tmp_path, capsys):
    with pytest.raises(ValueError, match="--rate: rate must be"):
        replay_of(tmp_path, rate="fast")
    with pytest.raises(ValueError, match="params file .*replay rate"):
        replay_of(tmp_path, {"rate": -3})
    out = tmp_path / "never"
    code = cli.main(["reprocess", str(SAMPLE), "--out", str(out), "--rate", "fast",
                     "--quiet"])
    assert code == 2 and not out.exists()
    assert "--rate: rate must be a positive factor or 'afap'" in capsys.readouterr().err


def test_the_command_line_passes_rate_and_clock():
    args = cli.build_parser().parse_args(["reprocess", "b", "--out", "o", "--rate", "100",
                                          "--clock", "10"])
    assert (args.rate, args.clock) == ("100", 10.0)
    args = cli.build_parser().parse_args(["reprocess", "b", "--out", "o"])
    assert (args.rate, args.clock) == (None, None)


def test_factors_read_well_at_every_scale():
    assert [format_factor(f) for f in (12345.6, 98.76, 0.25)] == ["12,346x", "98.8x", "0.25x"]
