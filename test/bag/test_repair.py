"""repair(): a truncated or SIGKILLed bag gets back every fsynced message and a metadata.yaml."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from epc_ros.bag.reader import BagReader, repair
from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter
from epc_ros.tools.child_processes import popen_tied

REPO = Path(__file__).resolve().parents[2]
STRING = "std_msgs/msg/String"


def serialized(index: int) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[STRING](data=f"message {index}"), STRING))


class StepClock:
    """A fake monotonic clock the test advances, to place fsyncs exactly."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def write_crashed_bag(path: Path, count: int, sync_every: int) -> list[tuple[int, int]]:
    """Write `count` messages, fsyncing every `sync_every`, and 'crash' (never close).

    Returns (file size, messages kept) after every fsync.
    """
    clock = StepClock()
    writer = BagWriter(path, flush_period_s=1.0, clock=clock).open()
    writer.add_topic("/chatter", STRING)
    writer.add_topic("/other", STRING)
    syncs = [(os.path.getsize(writer.file_paths[-1]), 0)]
    for index in range(count):
        if index % sync_every == 0 and index:
            clock.now += 1.0  # the next write is past the flush period: it fsyncs first...
        writer.write("/chatter" if index % 3 else "/other", serialized(index), index)
        if clock.now and writer.kept_message_count != syncs[-1][1]:
            syncs.append((os.path.getsize(writer.file_paths[-1]), writer.kept_message_count))
    return syncs  # the writer is dropped unclosed: no summary, no metadata.yaml


@pytest.mark.parametrize("seed", range(6))
def test_cut_at_a_random_offset_recovers_every_fsynced_message(tmp_path, seed):
    bag = tmp_path / "crashed"
    syncs = write_crashed_bag(bag, count=600, sync_every=40)
    mcap = bag / "crashed_0.mcap"
    cut = random.Random(seed).randrange(8, mcap.stat().st_size + 1)
    with open(mcap, "r+b") as handle:
        handle.truncate(cut)
    fsynced = max(kept for size, kept in syncs if size <= cut)
    assert not (bag / "metadata.yaml").exists()

    report = repair(bag)

    assert report.message_count >= fsynced
    assert report.files[0].rewritten
    with BagReader(bag, strict=True) as reader:  # now a complete, indexed bag
        stamps = [m.log_time_ns for m in reader.messages(deserialize=False)]
    assert stamps == list(range(len(stamps)))  # a prefix, in order, nothing invented
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == report.message_count
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    assert counts == {"/chatter": sum(1 for s in stamps if s % 3),
                      "/other": sum(1 for s in stamps if s % 3 == 0)}
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == report.message_count


KILLED_WRITER = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[2])
    from epc_ros.bag.writer import BagWriter
    from epc_ros.bag.typestore import typestore
    store = typestore()
    cls = store.types['std_msgs/msg/String']
    writer = BagWriter(sys.argv[1], flush_period_s=float(sys.argv[3])).open()
    writer.add_topic('/chatter', 'std_msgs/msg/String')
    print('started', flush=True)
    index = 0
    while True:
        data = bytes(store.serialize_cdr(cls(data=str(index)), 'std_msgs/msg/String'))
        writer.write('/chatter', data, time.time_ns())
        index += 1
        time.sleep(0.0005)
""")


def test_sigkill_loses_only_the_last_flush_period(tmp_path):
    bag = tmp_path / "killed"
    flush_period_s = 0.25
    process = popen_tied(
        [sys.executable, "-c", KILLED_WRITER, str(bag), str(REPO), str(flush_period_s)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "started"
        time.sleep(1.6)
        killed_at_ns = time.time_ns()
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait(timeout=10)
    report = repair(bag)
    with BagReader(bag, strict=True) as reader:
        messages = list(reader.messages())
    values = [int(m.message.data) for m in messages]
    assert values == list(range(len(values)))  # nothing lost before the last recovered one
    older = killed_at_ns - int((flush_period_s + 0.05) * 1e9)
    newest = messages[-1].log_time_ns
    assert newest >= older, (
        f"lost {(killed_at_ns - newest) / 1e9:.3f} s before the kill (> the flush period)")
    assert report.recovered_count == len(values) > 100  # (>~600 Hz when the machine is idle)


def test_stale_metadata_is_regenerated_and_intact_files_untouched(tmp_path):
    bag = tmp_path / "done"
    with BagWriter(bag) as writer:
        writer.add_topic("/chatter", STRING)
        for index in range(30):
            writer.write("/chatter", serialized(index), index)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    before = (bag / "done_0.mcap").read_bytes()
    report = repair(bag)
    assert not report.files[0].rewritten and report.message_count == 30
    assert (bag / "done_0.mcap").read_bytes() == before
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 30 and info["relative_file_paths"] == ["done_0.mcap"]


def test_corrupt_chunk_is_reported_and_the_rest_before_it_kept(tmp_path):
    bag = tmp_path / "rot"
    write_crashed_bag(bag, count=200, sync_every=50)  # chunks of 50 messages
    mcap = bag / "rot_0.mcap"
    data = bytearray(mcap.read_bytes())
    data[len(data) * 3 // 4] ^= 0xFF  # flip a byte inside a later chunk
    mcap.write_bytes(bytes(data))
    with BagReader(bag) as reader:
        assert reader.damage and "rot_0.mcap" in str(reader.damage[0])
        kept = [m.log_time_ns for m in reader.messages(deserialize=False)]
    assert kept == list(range(len(kept))) and len(kept) >= 50
    report = repair(bag, keep_original=True)
    assert report.message_count == len(kept)
    assert (bag / "rot_0.mcap.orig").exists()
    assert json.dumps(str(report.files[0].damage)).count("rot_0.mcap") == 1
