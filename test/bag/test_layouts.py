"""Bags in every layout rosbag2 has written: metadata versions 4-9, sqlite3 and MCAP, zstd file
and message compression, split files, no metadata.yaml; the reader and `bag info` read all."""

from __future__ import annotations

from pathlib import Path

import pytest
import zstandard
from rosbags.interfaces import QosDurability
from rosbags.rosbag2 import CompressionMode, StoragePlugin

from epc_ros.bag.reader import BagReader, BagReadError, decompress_message, storage_files
from epc_ros.bag.typestore import typestore
from epc_ros.bag.writer import BagWriter
from epc_ros.tools.bag_tools import info

from helpers.foreign_bags import write_in_layout

TEXTS = [f"message {index}" for index in range(25)]
LAYOUTS = [(version, storage, compression)
           for version in range(4, 10)
           for storage in (StoragePlugin.SQLITE3, StoragePlugin.MCAP)
           for compression in (CompressionMode.NONE, CompressionMode.FILE,
                               CompressionMode.MESSAGE)
           if not (storage == StoragePlugin.MCAP and compression == CompressionMode.MESSAGE)]


def layout_id(layout) -> str:
    version, storage, compression = layout
    return f"v{version}-{storage.name.lower()}-{compression.name.lower()}"


@pytest.mark.parametrize("with_metadata", [True, False], ids=["metadata", "no-metadata"])
@pytest.mark.parametrize("layout", LAYOUTS, ids=layout_id)
def test_every_layout_reads_completely(tmp_path, capsys, layout, with_metadata):
    version, storage, compression = layout
    bag = write_in_layout(tmp_path / "bag", TEXTS, version=version, storage=storage,
                          compression=compression)
    if compression == CompressionMode.FILE:
        assert all(f.name.endswith(".zstd") for f in storage_files(bag))
    if not with_metadata:
        (bag / "metadata.yaml").unlink()
    with BagReader(bag, strict=True) as reader:
        assert [m.message.data for m in reader.messages()] == TEXTS
        assert reader.topics["/chatter"].message_count == len(TEXTS)
        assert (reader.start_ns, reader.end_ns) == (1_000_000_000, 1_240_000_000)
        raw = [m.data for m in reader.messages(deserialize=False)]
    assert all(data[:2] == b"\x00\x01" for data in raw)  # CDR, decompressed
    assert info(str(bag)) == 0
    output = capsys.readouterr().out
    assert f"messages:  {len(TEXTS)}" in output and "duration:  240000000 ns" in output


def test_split_file_compressed_bag_of_ours_reads_in_order(tmp_path):
    """Twelve split files, each zstd-compressed (x_10 sorts after x_9), no metadata.yaml."""
    store = typestore()
    bag = tmp_path / "split"
    with BagWriter(bag, max_bag_duration_s=0.001) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        for index, text in enumerate(TEXTS[:12]):
            writer.write("/chatter", bytes(store.serialize_cdr(
                store.types["std_msgs/msg/String"](data=text), "std_msgs/msg/String")),
                1_000_000_000 + index * 1_000_000)
    for file in storage_files(bag):
        with open(file, "rb") as source, open(f"{file}.zstd", "wb") as target:
            zstandard.ZstdCompressor().copy_stream(source, target)
        file.unlink()
    (bag / "metadata.yaml").unlink()
    names = [f.name for f in storage_files(bag)]
    assert names[-3:] == ["split_9.mcap.zstd", "split_10.mcap.zstd", "split_11.mcap.zstd"]
    with BagReader(bag, strict=True) as reader:
        assert [m.message.data for m in reader.messages()] == TEXTS[:12]
        copies = Path(reader._decompressed.name)
        assert sorted(p.name for p in copies.iterdir())[:2] == ["split_0.mcap", "split_1.mcap"]
    assert not copies.exists()  # the decompressed copies go with the reader


@pytest.mark.parametrize("version", [4, 8, 9])
@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP],
                         ids=lambda s: s.name.lower())
def test_offered_qos_of_every_version_is_read(tmp_path, version, storage):
    bag = write_in_layout(tmp_path / "bag", TEXTS[:3], version=version, storage=storage)
    with BagReader(bag) as reader:
        (qos,) = reader.topics["/chatter"].offered_qos_profiles
    assert qos.durability == QosDurability.TRANSIENT_LOCAL


def test_a_corrupt_compressed_message_is_a_clear_error():
    frame = zstandard.ZstdCompressor().compress(b"\x00\x01\x00\x00abc")
    assert decompress_message(frame) == b"\x00\x01\x00\x00abc"
    for damaged in (frame[:-3], frame[:4] + b"\xff" * 12):
        with pytest.raises(BagReadError, match="zstd-compressed message does not decompress"):
            decompress_message(damaged)
    assert decompress_message(b"\x00\x01\x00\x00abc") == b"\x00\x01\x00\x00abc"
