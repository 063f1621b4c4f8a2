"""Atomic writes of text and bytes, capped reads of small input files, and the
bounded JSON reader (issue 25)."""

from __future__ import annotations

import json
import os
import stat
import threading

import pytest

from focalgrid.calib.core import (
    MAX_INT_DIGITS,
    InputError,
    bracket_depth,
    loads_json_capped,
    read_text_capped,
    write_bytes_atomic,
    write_files_atomic,
    write_text_atomic,
)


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
