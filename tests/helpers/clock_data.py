"""The clock stage's real inputs: a simulated bag run through the orbit and time tagging
stages (no DDS), as `hipcal solve` chains them, and the clock stage on their outputs."""
import pathlib

import yaml

from helpers.stages import drive
from hipcal_ros.bag import BagReader
from hipcal_ros.convert import to_block
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.clock import (
    OPS_EVENTS_TOPIC,
    ORBIT_EVENTS_TOPIC,
    SOLUTION_TOPIC,
    TAGGED_TOPIC,
    ClockConfig,
    ClockStage,
)
from hipcal_ros.estimators.orbit_events import OrbitStage
from hipcal_ros.estimators.time_tagging import TimeTagConfig, TimeTagStage, default_station_table

CONFIG = pathlib.Path(__file__).resolve().parents[2] / "hipcal_ros" / "config"
RAW = ("/hipparcos/tm/time_tags", "/hipparcos/orbit/ephemeris", OPS_EVENTS_TOPIC)


def station_table(goldstone_from_launch: bool):
    if goldstone_from_launch:   # the stress scenario brings Goldstone forward: its params file
        doc = yaml.safe_load((CONFIG / "timetag_stress.yaml").read_text())
        return doc["timetag"]["ros__parameters"]["stations"]
    return default_station_table()


def upstream(run, goldstone_from_launch=True, timetag_params=None):
    """[(topic, block)] the clock stage consumes, in the order `hipcal solve` delivers them."""
    orbit = OrbitStage(config_from(OrbitStage.Config, {}))
    timetag = TimeTagStage(config_from(TimeTagConfig, {
        "stations": station_table(goldstone_from_launch), **(timetag_params or {})}))
    out = []

    def route(topic, block):
        if topic == OPS_EVENTS_TOPIC:
            out.append((topic, block))
        for stage in (timetag, orbit):   # the orbit stage times its events by the corrected
            if topic in stage.inputs:
                for t, b in stage.on_block(topic, block):
                    out.append((t, b))
                    route(t, b)
    for raw, msg in BagReader(run / "raw").decoded(list(RAW)):
        route(raw.topic, to_block(msg))
    for stage in (timetag, orbit):       # upstream first, as `hipcal solve` flushes
        for t, b in stage.on_end():
            out.append((t, b))
            route(t, b)
    return [(t, b) for t, b in out if t in (TAGGED_TOPIC, ORBIT_EVENTS_TOPIC,
                                             OPS_EVENTS_TOPIC)]


def run_clock(blocks, **params):
    """(stage, its ClockSolutions in publication order, rejections); the bridged station
    delays it publishes too are in ``stage.bridges_published`` (counted) only."""
    stage, out, rejected = drive(ClockStage, config_from(ClockConfig, params), blocks)
    return stage, [b for t, b in out if t == SOLUTION_TOPIC], rejected


def latest(solutions):
    """orbit -> the latest revision."""
    best = {}
    for s in solutions:
        if s.orbit not in best or s.revision >= best[s.orbit].revision:
            best[s.orbit] = s
    return best
