"""``hosm bag reindex`` of an MCAP file cut at several points recovers exactly the messages of
the chunks that were complete before the cut.

What must come back is told by the intact file itself, through the ``mcap`` library's
seeking reader (its chunk index: which chunks end before the cut, and which messages they
hold), not by the recovery code.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from mcap.reader import make_reader

from hosm_ros.bag.reader import info, messages
from hosm_ros.bag.repair import reindex, scan_mcap
from hosm_ros.bag.typestore import typestore_with
from hosm_ros.bag.writer import BagError, BagWriter
from unit.test_bag import RELIABLE, STATE, state

STEPS = 4000


@pytest.fixture(scope='module')
def intact(tmp_path_factory):
    """A closed bag of STEPS plant states in many zstd chunks (flushed every 250 steps)."""
    store = typestore_with([STATE])
    path = tmp_path_factory.mktemp('recovery') / 'bag'
    writer = BagWriter(path, 'mcap', 'zstd')
    writer.add_topic('/plant/state', STATE, [RELIABLE])
    for k in range(STEPS):
        writer.write('/plant/state', k * 1_000_000, bytes(store.serialize_cdr(state(store, k, np.sin(k)), STATE)))
        if k % 250 == 249:
            writer.flush()
    writer.close()
    return path / info(path).files[0]


def complete_before(file, cut: int) -> list[int]:
    """Log times of the messages in the chunks of ``file`` that end at or before byte ``cut``."""
    with file.open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        kept = [c for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= cut]
        times = []
        for _, _, message in reader.iter_messages():
            times.append(message.log_time)
    starts = sorted((c.message_start_time, c.message_end_time) for c in kept)
    return [t for t in times if any(a <= t <= b for a, b in starts)]


def chunk_ends(file) -> list[int]:
    with file.open('rb') as f:
        return sorted(c.chunk_start_offset + c.chunk_length for c in make_reader(f).get_summary().chunk_indexes)


@pytest.mark.parametrize('where', ['inside the first chunk', 'on a chunk boundary', 'one byte after a boundary',
                                   'in the middle', 'inside the last chunk', 'before the summary'])
def test_a_cut_file_gives_back_the_messages_of_its_complete_chunks(intact, tmp_path, where):
    size = intact.stat().st_size
    ends = chunk_ends(intact)
    assert len(ends) >= 10, 'the bag has many chunks'
    cut = {'inside the first chunk': ends[0] - 100, 'on a chunk boundary': ends[3], 'one byte after a boundary':
           ends[5] + 1, 'in the middle': size // 2, 'inside the last chunk': ends[-1] - 7,
           'before the summary': ends[-1] + 3}[where]
    bag = tmp_path / 'killed'
    bag.mkdir()
    (bag / intact.name).write_bytes(intact.read_bytes()[:cut])
    want = complete_before(intact, cut)
    report = reindex(bag)
    got = [stamp for _, stamp, _ in messages(report.output, ['/plant/state'])]
    assert got == want, f'cut at {cut} of {size} bytes'
    steps = [m.step for _, _, m in messages(report.output, ['/plant/state'])]
    assert steps == list(range(len(want))), 'messages come back whole, in order'
    assert report.chunks == sum(1 for e in ends if e <= cut)
    assert report.lost_bytes < cut and (report.lost_bytes == 0) == (cut in ends), report.lost_bytes
    assert (bag / intact.name).stat().st_size == cut, 'the damaged bag is left as it is'


def test_an_intact_file_loses_nothing_and_a_file_is_taken_as_well_as_its_folder(intact, tmp_path):
    copy = tmp_path / 'copy.mcap'
    shutil.copy(intact, copy)
    report = reindex(copy)
    assert report.lost_bytes == 0 and report.counts == {'/plant/state': STEPS}
    assert report.output == tmp_path / 'copy_reindexed'
    assert info(report.output).message_count == STEPS


def test_a_damaged_chunk_ends_the_recovery_before_it(intact, tmp_path):
    data = bytearray(intact.read_bytes())
    ends = chunk_ends(intact)
    data[ends[4] - 40] ^= 0xFF                 # a flipped byte inside the compressed data of chunk 5
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(bytes(data[:ends[-1]]))
    found = scan_mcap(broken)
    steps = sorted(t for _, t, _ in found.messages)
    assert found.chunks == 4 and steps == complete_before(intact, ends[3])


def test_something_that_is_not_mcap_is_refused(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'x.mcap').write_bytes(b'PK\x03\x04 a zip file, not a bag')
    with pytest.raises(BagError, match='not an MCAP file'):
        reindex(bag)


def test_a_recovered_bag_is_written_as_the_recorder_writes_one(intact, tmp_path):
    """CRCs that a checking reader verifies, the distro, and the definitions the bag came with
    (not the installed ones): the recovered file holds the schema of the damaged one."""
    from hosm_ros.environment import ros_distro
    copy = tmp_path / 'copy.mcap'
    shutil.copy(intact, copy)
    report = reindex(copy)
    meta = info(report.output)
    assert meta.distro == ros_distro() != "rosbags"
    (recovered,) = report.output.glob('*.mcap')
    with intact.open('rb') as a, recovered.open('rb') as b:
        before, after = make_reader(a).get_summary(), make_reader(b).get_summary()
        assert [s.data for s in after.schemas.values()] == [s.data for s in before.schemas.values()]
        assert sum(1 for _ in make_reader(b, validate_crcs=True).iter_messages()) == STEPS
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    with recovered.open('rb') as b:
        chunks = [r for r in StreamReader(b, skip_magic=False, emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks), 'every chunk has its CRC'
