"""Params files are generated: each calibration's shipped file holds every field of its
stage's config dataclass at its default (same type back from YAML) with its description, and
the writer keeps floats floats and ranges in the comments (ROS-free)."""
import pathlib

import pytest
import yaml

from hipcal_ros.framework.params import Param, config_params, render
from hipcal_ros.framework.registry import calibrations

CONFIG = pathlib.Path(__file__).resolve().parents[2] / "hipcal_ros" / "config"


@pytest.mark.parametrize("name", sorted(calibrations()))
def test_a_calibrations_params_file_holds_its_config_dataclass_field_for_field(name):
    plugin = calibrations()[name]
    text = (CONFIG / plugin.params).read_text()
    values = yaml.safe_load(text)[name]["ros__parameters"]
    fields = config_params(plugin.stage_class().Config)
    assert fields
    for p in fields:
        assert p.name in values, p.name
        assert values[p.name] == p.default and type(values[p.name]) is type(p.default), p.name
        first_words = " ".join(p.description.split()[:4])
        assert first_words in " ".join(line.strip(" #") for line in text.splitlines()), p.name
    names = list(values)
    assert names[:len(fields)] == [p.name for p in fields]   # the stage's own come first


def test_the_writer_keeps_types_and_says_type_range_and_choices():
    params = [Param("gap_s", 120.0, "Gap, s", "float", 0.0, None),
              Param("tiny", 3e-10, "A prior, 1/s", "float"),
              Param("whole", 2.0, "A float that looks whole", "float", 1.0, 10.0),
              Param("model", "spline", "Model", "str", choices=("spline", "cubic")),
              Param("names", [""], "Names", "str[]"),
              Param("long", [f"/hipcal/topic/number_{k}" for k in range(8)], "Topics", "str[]"),
              Param("regex", "^/hipcal/(?!flow/)", "Regex", "str", read_only=True)]
    text = render("demo", params, "A demo node.")
    back = yaml.safe_load(text)["demo"]["ros__parameters"]
    assert back == {p.name: p.default for p in params}
    assert all(type(back[p.name]) is type(p.default) for p in params)
    assert "# Gap, s [float; 0..]" in text and "[float; 1..10]" in text
    assert "one of spline, cubic" in text and "read-only" in text
    assert "    long:\n      - /hipcal/topic/number_0\n" in text      # a long list: one a line
    assert max(len(line) for line in text.splitlines()) <= 100
