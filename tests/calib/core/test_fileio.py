"""calib/core/fileio.py: ``WxH`` pairs in every spelling the command line accepts
and nothing else; JSON of numpy values; atomic writes of text and bytes that leave
the old file and no temporary file behind when they fail, several files all or
nothing; capped reads of small input files and the bounded JSON reader."""

from __future__ import annotations

import json
import os
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

from focalgrid.calib.core import (
    MAX_INT_DIGITS,
    InputError,
    bracket_depth,
    fileio,
    loads_json_capped,
    read_text_capped,
    write_bytes_atomic,
    write_files_atomic,
    write_text_atomic,
)

MSG = "--board wants WxH"


@pytest.mark.parametrize(
    "text", ["9x6", "9X6", " 9x6 ", *(f"9{s}6" for s in fileio.PAIR_SEPARATORS)]
)
def test_parse_pair_spellings(text):
    got = fileio.parse_pair(text, int, MSG)
    assert got == (9, 6) and all(type(v) is int for v in got)


def test_parse_pair_floats_and_pairs():
    assert fileio.parse_pair("342.05,235.98", float, MSG) == (342.05, 235.98)
    assert fileio.parse_pair((1920, 1080), int, MSG) == (1920, 1080)
    assert fileio.parse_pair([1.5, "2"], float, MSG) == (1.5, 2.0)


@pytest.mark.parametrize(
    "value", ["9", "9x6x3", "ax6", "9x", "", "1.5x2", (1, 2, 3), (1,), None, 7]
)
def test_parse_pair_refuses_with_the_callers_message(value):
    with pytest.raises(InputError) as info:
        fileio.parse_pair(value, int, MSG)
    assert str(info.value) == MSG
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_json_default_numpy_paths_and_to_dict():
    class Thing:
        def to_dict(self):
            return {"a": np.float32(0.5)}

    obj = {
        "arr": np.arange(6, dtype=np.int16).reshape(2, 3),
        "f": np.float64(1.25),
        "i": np.int64(3),
        "b": np.bool_(True),
        "p": Path("a") / "b.json",
        "t": Thing(),
    }
    back = json.loads(json.dumps(obj, default=fileio.json_default))
    assert back == {
        "arr": [[0, 1, 2], [3, 4, 5]],
        "f": 1.25,
        "i": 3,
        "b": True,
        "p": str(Path("a") / "b.json"),
        "t": {"a": 0.5},
    }
    with pytest.raises(TypeError, match="set"):
        fileio.json_default({1, 2})


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_write_text_atomic_writes_with_the_usual_permissions(tmp_path):
    path = tmp_path / "new" / "deeper" / "out.txt"
    assert fileio.write_text_atomic(path, "héllo\n") == path
    assert path.read_text() == "héllo\n"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert _leftovers(path.parent) == []


def test_write_text_atomic_without_parents(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        fileio.write_text_atomic(
            tmp_path / "missing" / "x.txt", "x", make_parents=False
        )
    assert not (tmp_path / "missing").exists()


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing(tmp_path, monkeypatch):
    path = tmp_path / "out.txt"
    path.write_text("old")
    with pytest.raises(TypeError):
        fileio.write_text_atomic(path, object())  # fails while writing
    assert path.read_text() == "old" and _leftovers(tmp_path) == []

    def broken_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(InputError, match="disk gone"):
        fileio.write_text_atomic(path, "new")  # fails at the rename
    assert path.read_text() == "old" and _leftovers(tmp_path) == []


def test_write_texts_atomic_writes_them_all(tmp_path):
    (tmp_path / "b").mkdir()
    items = [(tmp_path / "a.txt", "A"), (tmp_path / "b" / "b.txt", "B")]
    assert fileio.write_texts_atomic(items) == [p for p, _ in items]
    assert [p.read_text() for p, _ in items] == ["A", "B"]


def test_write_texts_atomic_is_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with pytest.raises(TypeError):
        fileio.write_texts_atomic([(a, "new a"), (b, object())])
    assert a.read_text() == "old a" and not b.exists()
    assert _leftovers(tmp_path) == []
    # a missing folder is found before anything is written
    with pytest.raises(InputError, match="does not exist"):
        fileio.write_texts_atomic([(a, "new a"), (tmp_path / "no" / "c.txt", "c")])
    assert a.read_text() == "old a" and _leftovers(tmp_path) == []


def test_write_json_atomic_and_read_json(tmp_path):
    path = tmp_path / "x.json"
    obj = {"v": np.array([1.5, 2.0]), "n": np.int32(4)}
    fileio.write_json_atomic(path, obj, indent=2)
    text = path.read_text()
    assert text == json.dumps({"v": [1.5, 2.0], "n": 4}, indent=2) + "\n"
    assert fileio.read_json(path) == {"v": [1.5, 2.0], "n": 4}
    fileio.write_json_atomic(path, [1], trailing_newline=False)
    assert path.read_text() == "[\n 1\n]"


def test_read_json_of_a_missing_or_broken_file_is_none(tmp_path):
    assert fileio.read_json(tmp_path / "missing.json") is None
    (tmp_path / "bad.json").write_text("{not json")
    assert fileio.read_json(tmp_path / "bad.json") is None
    assert fileio.read_json(tmp_path) is None  # a folder: an OSError


def test_a_file_is_replaced_whole_with_the_usual_permissions(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    write_text_atomic(p, "new")
    assert p.read_text() == "new"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    assert [q.name for q in tmp_path.iterdir()] == ["a.txt"]


def test_a_failed_group_changes_nothing(tmp_path):
    first = tmp_path / "first.json"
    first.write_text("keep")
    (tmp_path / "folder").mkdir()
    with pytest.raises(InputError, match="folder"):
        write_files_atomic([(first, "new"), (tmp_path / "folder", b"x")])
    assert first.read_text() == "keep"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["first.json", "folder"]


def test_folders_it_made_are_removed_on_failure(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        write_files_atomic(
            [(tmp_path / "a" / "b" / "c.txt", "x"), (tmp_path / "file.txt" / "d", "y")],
            make_parents=True,
        )
    assert [q.name for q in tmp_path.iterdir()] == ["file.txt"]
    write_files_atomic([(tmp_path / "a" / "b" / "c.txt", "x")], make_parents=True)
    assert (tmp_path / "a" / "b" / "c.txt").read_text() == "x"


def test_a_missing_folder_is_an_error_unless_asked_for(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        write_bytes_atomic(tmp_path / "no" / "x.bin", b"1", make_parents=False)
    assert list(tmp_path.iterdir()) == []


def test_a_device_is_written_in_place_not_replaced():
    before = os.stat("/dev/null")
    write_text_atomic("/dev/null", "gone")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    with pytest.raises(InputError, match="No space"):
        write_text_atomic("/dev/full", "x")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_a_link_is_written_through_and_a_loop_refused(tmp_path):
    target = tmp_path / "target.txt"
    target.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    write_text_atomic(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    loop = tmp_path / "loop.txt"
    loop.symlink_to(loop)
    with pytest.raises(InputError, match="symbolic links"):
        write_text_atomic(loop, "x")
    assert loop.is_symlink()


def test_concurrent_writers_of_one_path_leave_a_whole_file(tmp_path):
    p = tmp_path / "same.bin"
    contents = [bytes([k]) * (200_000 + 1000 * k) for k in range(8)]
    seen, stop = [], threading.Event()

    def reader():
        while not stop.is_set():
            if p.exists():
                seen.append(p.read_bytes())

    def writer(k):
        for _ in range(20):
            write_bytes_atomic(p, contents[k])

    r = threading.Thread(target=reader)
    r.start()
    writers = [threading.Thread(target=writer, args=(k,)) for k in range(8)]
    for w in writers:
        w.start()
    for w in writers:
        w.join()
    stop.set()
    r.join()
    assert p.read_bytes() in contents
    assert seen and all(s in contents for s in seen)
    assert [q.name for q in tmp_path.iterdir()] == ["same.bin"]


def test_read_text_capped(tmp_path):
    p = tmp_path / "c.yml"
    p.write_text("a: 1\n")
    assert read_text_capped(p, "camera file", 10) == "a: 1\n"
    with pytest.raises(InputError, match="at most 4"):
        read_text_capped(p, "camera file", 4)
    p.write_bytes(b"a\0b")
    with pytest.raises(InputError, match="NUL"):
        read_text_capped(p, "camera file", 10)
    p.write_bytes(b"caf\xe9")
    with pytest.raises(InputError, match="UTF-8"):
        read_text_capped(p, "camera file", 10)
    with pytest.raises(InputError, match="folder"):
        read_text_capped(tmp_path, "camera file", 10)
    with pytest.raises(InputError, match="no such camera file"):
        read_text_capped(tmp_path / "none", "camera file", 10)
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    with pytest.raises(InputError, match="symbolic link"):
        read_text_capped(tmp_path / "loop", "camera file", 10)
    with pytest.raises(InputError, match="too long"):
        read_text_capped(tmp_path / ("x" * 5000), "camera file", 10)


def test_json_depth_and_integers_are_bounded():
    assert bracket_depth('{"a": "[[[[", "b": [[1]]}') == 3
    assert loads_json_capped("[[1]]", "f", max_depth=2) == [[1]]
    with pytest.raises(InputError, match="nests 200000 levels"):
        loads_json_capped("[" * 200000 + "]" * 200000, "f", max_depth=16)
    big = "9" * (MAX_INT_DIGITS + 1)
    with pytest.raises(InputError, match="digits"):
        loads_json_capped(f"[{big}]", "f", max_depth=4)
    assert loads_json_capped("[" + "9" * MAX_INT_DIGITS + "]", "f", max_depth=4)
    nan = loads_json_capped('{"a": NaN, "b": 1e309}', "f", max_depth=4)
    assert nan["a"] != nan["a"] and nan["b"] == float("inf")
    with pytest.raises(InputError, match="line 1 column 6"):
        loads_json_capped('{"a" 1}', "f", max_depth=4)
    assert json.loads("1") == 1
