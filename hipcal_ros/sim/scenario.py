"""Scenario files: the default (config/scenario_default.yaml) with a user's file merged over it."""
from __future__ import annotations

import copy
import pathlib

import yaml

DEFAULT_PATH = pathlib.Path(__file__).resolve().parents[1] / "config" / "scenario_default.yaml"


def merge(base: dict, override: dict, path: str = "") -> dict:
    """Deep-merge ``override`` into a copy of ``base``; unknown keys are an error (typos)."""
    out = copy.deepcopy(base)
    for key, value in (override or {}).items():
        where = f"{path}.{key}" if path else str(key)
        # a station may bring its own position (stations.X.lat_deg, ...): free keys there
        if key not in out and path not in ("stations", "gyros.units", "torques.solar_harmonics",
                                           "torques.other_harmonics") and not path.startswith("stations."):
            raise KeyError(f"scenario: unknown key '{where}'")
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value, where)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load(path=None, overrides: dict | None = None) -> dict:
    """The default scenario, with the file at ``path`` and then ``overrides`` merged over it."""
    scenario = yaml.safe_load(DEFAULT_PATH.read_text())
    if path is not None:
        scenario = merge(scenario, yaml.safe_load(pathlib.Path(path).read_text()) or {})
    if overrides:
        scenario = merge(scenario, overrides)
    return scenario
