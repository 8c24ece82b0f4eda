"""A process that writes EphemerisBlock k (utc_s = [k]) to a bag until it is signalled.

Usage: bag_writer_proc.py BAG_DIR — prints the number of messages written every 50.
"""
import sys

import numpy as np

from hipcal_ros.bag import BagWriter, install_signal_finalizer
from hipcal_ros.convert import to_msg
from hipcal_ros.topics import RAW_QOS

install_signal_finalizer()
writer = BagWriter(sys.argv[1], chunk_size=32 * 1024)
writer.add_topic("/hipparcos/orbit/ephemeris", "hipcal_msgs/msg/EphemerisBlock", [RAW_QOS])
noise = np.random.default_rng(0).normal(size=(6, 200))  # incompressible payload
k = 0
while True:
    msg = to_msg("hipcal_msgs/msg/EphemerisBlock", stamp_utc_s=6.3e8 + k,
                 utc_s=np.full(200, float(k)), x_m=noise[0], y_m=noise[1], z_m=noise[2],
                 vx_m_s=noise[3], vy_m_s=noise[4], vz_m_s=noise[5])
    writer.write_message("/hipparcos/orbit/ephemeris", msg, int((6.3e8 + k) * 1e9))
    k += 1
    if k % 50 == 0:
        print(k, flush=True)
