"""rosbag2-compatible MCAP: bag directories (metadata.yaml v9 + <name>_N.mcap) and bare files.

Conventions follow DESIGN.md so that rosbags, mcap-ros2-support, Foxglove and ``ros2 bag``
read what we write: profile ``ros2``, ``ros2msg`` schemas with dependencies appended, ``cdr``
channels carrying ``offered_qos_profiles`` and ``topic_type_hash``.
"""
from .reader import BagReader, BagReadError, NotMcapError, RawMessage, SkippedChunk, TopicInfo
from .recover import recover
from .writer import BagWriteError, BagWriter, close_open_writers, install_signal_finalizer

__all__ = ["BagReader", "BagReadError", "BagWriteError", "BagWriter", "NotMcapError",
           "RawMessage", "SkippedChunk", "TopicInfo",
           "close_open_writers", "install_signal_finalizer", "recover"]
