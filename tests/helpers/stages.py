"""Driving a calibration stage over blocks in one process, as ``hipcal solve`` does for one
stage: every block in order, then the end of stream."""


def drive(stage_class, config, blocks):
    """(stage, emitted (topic, block) pairs, rejections counted by reason) of ``stage_class``
    built with ``config`` and fed ``blocks`` ((topic, block) pairs)."""
    rejected: dict[str, int] = {}
    stage = stage_class(config, report=lambda reason, detail, n: rejected.__setitem__(
        reason, rejected.get(reason, 0) + n))
    out = []
    for topic, block in blocks:
        out += stage.on_block(topic, block)
    out += stage.on_end()
    return stage, out, rejected
