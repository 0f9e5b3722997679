"""Write and read throughput of tether_hil.bag for a bag of JointState states.

    python bench/bag_throughput.py [--messages 100000] [--dir /tmp/bench_bag]

Prints messages/s and MB/s (CDR payload) for BagWriter.write, read_bag, recover and, for
comparison, rosbags' reader. Numbers only: nothing here asserts a speed.
"""
from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tether_hil import bag

JOINT_STATE = 'sensor_msgs/msg/JointState'


def payloads(n: int) -> list[bytes]:
    ts = get_typestore(Stores.ROS2_JAZZY)
    header, stamp = ts.types['std_msgs/msg/Header'], ts.types['builtin_interfaces/msg/Time']
    out = []
    for k in range(n):
        msg = ts.types[JOINT_STATE](
            header=header(stamp=stamp(sec=5 * k, nanosec=0), frame_id=''),
            name=['phi', 'theta', 'length'], position=np.array([1e-3 * k, 0.0, 2e4 + k]),
            velocity=np.array([1e-4, 0.0, 0.0]), effort=np.array([0.0, 0.0, -40.0]))
        out.append(bytes(ts.serialize_cdr(msg, JOINT_STATE)))
    return out


def rate(label: str, n: int, nbytes: int, seconds: float) -> None:
    print(f'{label:<28} {n / seconds:>10,.0f} msg/s  {nbytes / seconds / 1e6:>7.1f} MB/s  '
          f'({seconds:.3f} s)')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=100_000)
    parser.add_argument('--dir', type=Path, default=None)
    args = parser.parse_args()
    root = args.dir or Path(tempfile.mkdtemp(prefix='bench_bag_'))
    shutil.rmtree(root, ignore_errors=True)
    data = payloads(args.messages)
    nbytes = sum(len(d) for d in data)
    ts = get_typestore(Stores.ROS2_JAZZY)
    topic = bag.TopicSpec('/tether/state', JOINT_STATE,
                          ts.generate_msgdef(JOINT_STATE, ros_version=2)[0],
                          bag.qos_yaml([bag.QosProfile('reliable', 'volatile', 'keep_last',
                                                       10)]),
                          ts.hash_rihs01(JOINT_STATE))
    print(f'{args.messages} JointState messages, {nbytes / args.messages:.0f} B each '
          f'({nbytes / 1e6:.1f} MB CDR)')

    t0 = time.perf_counter()
    with bag.BagWriter(root, [topic], metadata={}) as writer:
        for k, d in enumerate(data):
            writer.write('/tether/state', d, k * 1000)
    rate('BagWriter.write + close', args.messages, nbytes, time.perf_counter() - t0)
    size = writer.path.stat().st_size
    print(f'{"file size":<28} {size / 1e6:>10.2f} MB (zstd chunks)')

    t0 = time.perf_counter()
    recorded = bag.read_bag(root)
    rate('read_bag', len(recorded.messages), nbytes, time.perf_counter() - t0)

    t0 = time.perf_counter()
    with Reader(root) as reader:
        count = sum(1 for _ in reader.messages())
    rate('rosbags Reader.messages', count, nbytes, time.perf_counter() - t0)

    mcap = next(root.glob('*.mcap'))
    os.truncate(mcap, mcap.stat().st_size - 1)  # a healthy bag is left alone: cut its tail
    t0 = time.perf_counter()
    report = bag.recover(root)
    rate('recover (whole file)', report.message_count, nbytes, time.perf_counter() - t0)
    shutil.rmtree(root)


if __name__ == '__main__':
    main()
