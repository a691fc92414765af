"""rigidfold.atomic: one command's outputs appear together or not at all."""

from __future__ import annotations

import pytest

from rigidfold.atomic import (check_output_path, make_output_dir, output_transaction,
                              write_text_atomic)
from rigidfold.errors import InputError


def test_transaction_commits_all_outputs_at_the_end(tmp_path):
    with output_transaction():
        write_text_atomic(tmp_path / "a.txt", "a")
        write_text_atomic(tmp_path / "b.txt", "b")
        assert not (tmp_path / "a.txt").exists()        # deferred until the end
    assert (tmp_path / "a.txt").read_text() == "a" and (tmp_path / "b.txt").read_text() == "b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_failed_transaction_leaves_nothing(tmp_path):
    (tmp_path / "old.txt").write_text("old")
    with pytest.raises(InputError):
        with output_transaction():
            out = make_output_dir(tmp_path / "new" / "deeper")
            write_text_atomic(out / "a.txt", "a")
            write_text_atomic(tmp_path / "old.txt", "replaced")
            write_text_atomic(tmp_path / "missing" / "b.txt", "b")   # its folder is missing
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.txt"]
    assert (tmp_path / "old.txt").read_text() == "old"


def test_unwritable_outputs_named(tmp_path):
    (tmp_path / "file").write_text("x")
    for path, words in [(tmp_path / "nodir" / "a.txt", "does not exist"),
                        (tmp_path, "is a folder"),
                        (tmp_path / "file" / "a.txt", "not a folder"),
                        ("", "empty")]:
        with pytest.raises(InputError, match=words) as err:
            check_output_path(path)
        assert str(path) in str(err.value)
    with pytest.raises(InputError, match="too long"):
        write_text_atomic(tmp_path / ("n" * 300 + ".txt"), "x")
    with pytest.raises(InputError, match="is a file, not a folder"):
        make_output_dir(tmp_path / "file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
