"""Read tensorboardX event files without TensorBoard: {tag: [(step, value), ...]} (the last write of a step wins)."""
import struct
from pathlib import Path

from tensorboardX.proto import event_pb2


def read_scalars(tb_dir):
    out = {}
    for path in sorted(Path(tb_dir).glob("events.out.tfevents.*")):
        data = path.read_bytes()
        i = 0
        while i + 12 <= len(data):
            (n,) = struct.unpack("<Q", data[i : i + 8])
            if i + 12 + n + 4 > len(data):
                break
            ev = event_pb2.Event()
            ev.ParseFromString(data[i + 12 : i + 12 + n])
            i += 12 + n + 4
            for v in ev.summary.value:
                out.setdefault(v.tag, {})[ev.step] = v.simple_value
    return {k: sorted(d.items()) for k, d in out.items()}
