"""The one YAML-file reader: bad files are one line naming the file, never a hang or a
traceback (alias bombs, binary and UTF-16 files, directories, missing files)."""

import pytest

from visarm_core import files
from visarm_core.files import FileError, read_yaml
from visarm_core.scenario import ScenarioError, load_scenario

BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")
)


@pytest.mark.parametrize(
    "content, msg",
    [
        (BOMB.encode(), "expands to more than"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00", "not UTF-8 text|not a text file"),
        ("name: t\n".encode("utf-16"), "not UTF-8 text"),
        (b"a: [1, 2\n", "not valid YAML"),
    ],
    ids=["alias-bomb", "binary", "utf16", "broken"],
)
def test_bad_files_are_one_line(tmp_path, content, msg):
    f = tmp_path / "s.yaml"
    f.write_bytes(content)
    with pytest.raises(FileError, match=msg) as e:
        read_yaml(f, "scenario file")
    assert str(f) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ScenarioError, match=msg):
        load_scenario(f)


def test_missing_directory_and_oversized_files(tmp_path, monkeypatch):
    with pytest.raises(FileError, match="scenario file not found"):
        read_yaml(tmp_path / "nope.yaml", "scenario file")
    with pytest.raises(FileError, match="is a directory"):
        read_yaml(tmp_path, "scenario file")
    big = tmp_path / "big.yaml"
    big.write_text("a: 1\n" * 100)
    monkeypatch.setattr(files, "MAX_BYTES", 64)
    with pytest.raises(FileError, match="larger than"):
        read_yaml(big, "scenario file")


def test_shared_but_small_documents_are_fine():
    d = files.parse_yaml("base: &b {x: 1}\nc1: *b\nc2: *b\n", "t")
    assert d["c1"] == {"x": 1} and files.expanded_size(d) == 13  # 1 + 3 x (key + a 3-value map)
