"""Conversion of a 100 000-sample AttitudeBlock both ways, and CDR (de)serialization.

Baseline, measured in the same run: assigning the numpy arrays to the message fields directly
(the generated setters' slow path); reference for reading: bare np.asarray views without the
validation from_msg does.
"""
import time

import numpy as np
from hipcal_msgs.msg import AttitudeBlock
from rclpy.serialization import deserialize_message, serialize_message

from hipcal_ros.convert import from_msg, to_msg

N = 100_000
FIELDS = ("qx", "qy", "qz", "qw", "wx_rad_s", "wy_rad_s", "wz_rad_s")


def best_of(fn, repeats=5):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    rng = np.random.default_rng(0)
    arrays = {name: rng.normal(size=N) for name in FIELDS}
    arrays["obt_ticks"] = np.arange(N, dtype=np.uint64) * 491_520

    def naive_build():
        msg = AttitudeBlock()
        for name, values in arrays.items():
            setattr(msg, name, values)
        return msg

    t_naive, _ = best_of(naive_build, 3)
    t_build, msg = best_of(lambda: to_msg(AttitudeBlock, stamp_utc_s=6.3e8, **arrays))
    t_ser, data = best_of(lambda: serialize_message(msg))
    t_deser, received = best_of(lambda: deserialize_message(data, AttitudeBlock))
    t_read, back = best_of(lambda: from_msg(received))
    t_naive_read, _ = best_of(lambda: {n: np.asarray(getattr(received, n)) for n in arrays})
    assert all(np.array_equal(back[n], arrays[n]) for n in arrays)

    samples = N
    rows = [
        ("baseline: assign numpy arrays to fields", t_naive),
        ("to_msg (validated, array.array buffers)", t_build),
        ("serialize_message", t_ser),
        ("deserialize_message", t_deser),
        ("from_msg (validated, np.frombuffer views)", t_read),
        ("reference: np.asarray views, no validation", t_naive_read),
    ]
    print(f"AttitudeBlock of {N} samples ({len(data) / 1e6:.1f} MB CDR), best of 5")
    for label, seconds in rows:
        print(f"  {label:<44} {seconds * 1e3:8.2f} ms  {samples / seconds / 1e6:8.1f} M samples/s")
    print(f"  to_msg is {t_naive / t_build:.0f}x faster than the baseline build; "
          f"from_msg's validation (lengths, finiteness) costs {(t_read - t_naive_read) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
