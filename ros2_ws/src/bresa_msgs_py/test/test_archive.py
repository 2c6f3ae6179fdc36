"""``bresa_msgs_py.archive``: a zip archive (what torch.save and torch.jit.save write) is whole, truncated,
not a zip, or has a record whose bytes changed after it was written."""

import io
import zipfile

from bresa_msgs_py.archive import archive_damage


def _archive(path):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:  # (torch stores its records uncompressed too)
        z.writestr("archive/data.pkl", b"p" * 300)
        z.writestr("archive/data/0", bytes(range(256)) * 4)
    return path.read_bytes()


def test_a_whole_archive_truncated_or_changed(tmp_path):
    path = tmp_path / "checkpoint.pt"
    whole = _archive(path)
    assert archive_damage(path) is None
    at = whole.index(bytes(range(256))) + 10
    path.write_bytes(whole[:at] + bytes([whole[at] ^ 1]) + whole[at + 1 :])  # one bit of a record
    assert (
        archive_damage(path)
        == "its record archive/data/0 fails its CRC-32 check: its bytes changed after it was written"
    )
    path.write_bytes(whole[: len(whole) // 2])
    assert archive_damage(path).startswith("not a whole zip archive")
    path.write_bytes(b"not a zip archive")
    assert archive_damage(path).startswith("not a whole zip archive")


def test_torch_writes_the_crcs_that_it_does_not_check(tmp_path):
    import torch

    buf = io.BytesIO()
    torch.save({"w": torch.arange(64.0)}, buf)
    whole = buf.getvalue()
    path = tmp_path / "t.pt"
    path.write_bytes(whole)
    assert archive_damage(path) is None
    at = whole.index(torch.arange(64.0).numpy().tobytes()) + 8
    path.write_bytes(whole[:at] + bytes([whole[at] ^ 0xFF]) + whole[at + 1 :])
    assert not torch.equal(torch.load(path)["w"], torch.arange(64.0))  # loaded, other values
    assert "fails its CRC-32 check" in archive_damage(path)
