"""calib/core/fileio.py: ``WxH`` pairs in every spelling the command line accepts
and nothing else; JSON of numpy values; atomic writes that leave the old file and
no temporary file behind when they fail; several files written all or nothing."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from focalgrid.calib.core import fileio
from focalgrid.calib.core.errors import InputError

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
        fileio.write_text_atomic(path, b"not text")  # fails while writing
    assert path.read_text() == "old" and _leftovers(tmp_path) == []

    def broken_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk gone"):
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
        fileio.write_texts_atomic([(a, "new a"), (b, b"not text")])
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
