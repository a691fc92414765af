"""rig.job: a G-code job and its sidecar are checked before a port is opened."""

from __future__ import annotations

import json

import pytest

from rigidfold.errors import InputError
from rig.job import validate_job

GCODE = "G21\nG90\nM4 S0\nG0 X1 Y1 S0\nM4\nG1 X2 Y1 F600 S100\nG0 X3 Y3 S0\nM4\n" \
        "G1 X4 Y3 F600 S100\nM5 S0\nM2\n"


def _job(tmp_path, gcode=GCODE, side=None):
    p = tmp_path / "job.gcode"
    p.write_text(gcode)
    if side is not None:
        p.with_suffix(".json").write_text(json.dumps(side))
    return p


def _side(**edit):
    side = {"format": "rigidfold-gcode-sidecar", "version": 1, "header_lines": 3,
            "paths": [{"path": 1, "first_line": 4, "last_line": 6},
                      {"path": 2, "first_line": 7, "last_line": 9}]}
    side.update(edit)
    return side


def test_good_job_passes(tmp_path):
    validate_job(_job(tmp_path, side=_side()))
    validate_job(_job(tmp_path))                    # no sidecar: fine


@pytest.mark.parametrize("line, words", [("G1 X", "the word X has no number"),
                                         ("G1 Xnan Y0", "the word X has no number"),
                                         ("G1 X1e309", "E is not a G-code word"),
                                         ("G1 Q5", "Q is not a G-code word")])
def test_bad_words(tmp_path, line, words):
    with pytest.raises(InputError, match=words):
        validate_job(_job(tmp_path, GCODE.replace("G1 X2 Y1 F600 S100", line)))


@pytest.mark.parametrize("edit, words", [
    ({"header_lines": -1}, "header_lines = -1 is outside"),
    ({"header_lines": 10 ** 12}, "is outside the G-code file's 11 lines"),
    ({"paths": [{"path": 1, "first_line": -5, "last_line": 6}]}, "path 1 runs from line -5"),
    ({"paths": [{"path": 1, "first_line": 4, "last_line": 10 ** 15}]}, "<= 11"),
    ({"paths": [{"path": 1, "first_line": 7, "last_line": 9},
                {"path": 2, "first_line": 4, "last_line": 6}]}, "after the header and the"),
    ({"paths": [{"path": 2, "first_line": 4, "last_line": 6}]}, "expected 1"),
    ({"paths": 7}, "paths must be a list"),
    ({"format": "x"}, "not a rigidfold G-code sidecar"),
    ({"header_lines": 3.5}, "must be an integer"),
])
def test_bad_sidecars_named(tmp_path, edit, words):
    with pytest.raises(InputError, match=words) as err:
        validate_job(_job(tmp_path, side=_side(**edit)))
    assert err.value.source.endswith("job.json")
