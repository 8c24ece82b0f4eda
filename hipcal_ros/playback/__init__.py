"""Playback core of the replay node, free of ROS: sources (a bag, the simulator), topic
selection, the pacing clock with an injected ``now()``, credits and the gate of flow control,
and the player state machine."""
from .clock import PacingClock, parse_rate
from .credits import Credits, Gate, InputLedger
from .player import FINISHED, PAUSED, PLAYING, WAITING, Player, PlayOptions
from .sources import BagSource, Item, Selection, SimSource, qos_for

__all__ = ["BagSource", "Credits", "FINISHED", "Gate", "InputLedger", "Item", "PAUSED",
           "PLAYING", "PacingClock", "PlayOptions", "Player", "Selection", "SimSource",
           "WAITING", "parse_rate", "qos_for"]
