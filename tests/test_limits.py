"""rigidfold.limits: a limit, the variable that raises it, and the readers using it."""

from __future__ import annotations

import json

import pytest

from rigidfold.errors import InputError
from rigidfold.foldfile import read_fold
from rigidfold.limits import check_json_depth, limit


def test_limit_from_environment(monkeypatch):
    assert limit("RIGIDFOLD_MAX_DEPTH") == 200
    monkeypatch.setenv("RIGIDFOLD_MAX_DEPTH", "5")
    assert limit("RIGIDFOLD_MAX_DEPTH") == 5
    with pytest.raises(InputError, match="RIGIDFOLD_MAX_DEPTH"):
        check_json_depth([[[[[[1]]]]]])
    check_json_depth([[[[1]]]])


def test_fold_reader_limits_name_file_limit_and_variable(tmp_path, monkeypatch):
    p = tmp_path / "t.fold"
    p.write_text(json.dumps({"vertices_coords": [[0, 0], [1, 0], [0, 1]],
                             "faces_vertices": [[0, 1, 2]], "rigidfold:meta": {"a": [[[1]]]}}))
    read_fold(p)
    monkeypatch.setenv("RIGIDFOLD_MAX_VERTICES", "2")
    with pytest.raises(InputError, match=r"t\.fold: vertices_coords entries: 3 is more than "
                                         r"the limit of 2 \(raise it with the environment "
                                         r"variable RIGIDFOLD_MAX_VERTICES\)"):
        read_fold(p)
    monkeypatch.delenv("RIGIDFOLD_MAX_VERTICES")
    monkeypatch.setenv("RIGIDFOLD_MAX_DEPTH", "3")
    with pytest.raises(InputError, match="RIGIDFOLD_MAX_DEPTH"):
        read_fold(p)
