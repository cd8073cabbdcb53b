"""The recorder's MCAP message path (one struct pack) writes the bytes mcap's add_message writes."""

from __future__ import annotations

import random

import pytest

from hosm_ros.bag import writer as writer_mod
from hosm_ros.bag.reader import messages
from hosm_ros.bag.writer import BagWriter, _McapFile, _MessageAppender, _Topic

TOPICS = ('/plant/state', '/plant/command', '/khan/status', '/clock')


def _write(path, compression: str, fast: bool, records: list[tuple[str, int, bytes]]) -> bytes:
    file = _McapFile(path, compression)
    assert file._appender is not None     # the pinned mcap version: the fast path is on
    if not fast:
        file._appender = None
    info = _Topic('std_msgs/msg/String', (), 'string data', 'RIHS01_' + '0' * 64)
    for topic in TOPICS:
        file.add_topic(topic, info)
    sizes = []
    for i, (topic, stamp, data) in enumerate(records):
        file.write(topic, stamp, data)
        if i % 997 == 0:
            sizes.append(file.size())
        if i == len(records) // 2:
            file.flush()                 # a chunk closed early, as the recorder's flush timer does
    file.close('serialized: metadata', 'kilted')
    return path.read_bytes() + repr(sizes).encode()


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_both_paths_write_the_same_file(tmp_path, monkeypatch, compression):
    monkeypatch.setattr(_McapFile, 'CHUNK_SIZE', 4096)    # many chunks, each ended by its size
    rng = random.Random(13)
    records, stamp = [], 10**18
    for _ in range(6000):
        stamp += rng.choice((0, 1, 1_000_000, -500))      # equal, increasing and earlier stamps
        records.append((rng.choice(TOPICS), stamp, rng.randbytes(rng.choice((0, 4, 60, 301, 5000)))))
    fast = _write(tmp_path / 'fast.mcap', compression, True, records)
    slow = _write(tmp_path / 'slow.mcap', compression, False, records)
    assert len(fast) > 100_000 and fast == slow


def test_another_mcap_version_uses_add_message(tmp_path, monkeypatch):
    monkeypatch.setattr(writer_mod.mcap, '__version__', '9.9.9')
    assert _McapFile(tmp_path / 'x.mcap', 'none')._appender is None
    monkeypatch.undo()
    assert _MessageAppender.for_writer(_McapFile(tmp_path / 'y.mcap', 'none')._mcap) is not None


def test_a_bag_written_on_the_fast_path_reads_back(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    bag = BagWriter(tmp_path / 'bag', compression='zstd')
    bag.add_topic('/text', 'std_msgs/msg/String')
    sent = [f'message {i}' * (i % 7) for i in range(3000)]
    for i, text in enumerate(sent):
        bag.write('/text', 1000 + i, serialize_message(String(data=text)))
    bag.close()
    got = [(t, m.data) for _topic, t, m in messages(tmp_path / 'bag')]
    assert got == [(1000 + i, text) for i, text in enumerate(sent)]
