"""The command line's contract under bad input, by a seeded fuzzer (tests/fuzzing.py).

For every command and input kind: exit 0, 2 or 3 (never a traceback), one stderr line of
bounded length on exit 2, no Python warning on stderr, no output left after exit 2, no
non-finite number in any file written, no hang, memory under 1 GiB (address-space limit
of the worker processes). The fixed cases reproduce each class of failure issue 13 lists,
with the exit code and message they must give now.

Measured on 2 shared cores (see the commit message for the counts of the run).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import fuzzing

pytestmark = pytest.mark.skipif(not fuzzing.shared_corpus().is_dir(),
                                reason="shared corpus not found")


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return fuzzing.build_seeds(tmp_path_factory.mktemp("seeds"))


def _assert_contract(outcomes):
    bad = [o for o in outcomes if o.problems]
    assert not bad, "\n".join(f"{o.id} {o.kind} rc={o.rc} {o.problems}: {o.argv}\n"
                              f"{o.stderr[-600:]}" for o in bad[:10])


def test_issue_cases_each_class_reproduced_and_handled(seeds, tmp_path):
    """Each class of the issue (tracebacks, NaN/inf accepted, hangs, memory, sidecars,
    multi-line stderr, outputs left behind) as one case, with its expected answer."""
    table = fuzzing.issue_cases(seeds)
    outcomes, peak_kb = fuzzing.run_cases([c for c, _, _ in table], tmp_path / "run")
    _assert_contract(outcomes)
    by_id = {o.id: o for o in outcomes}
    for case, rc, fragment in table:
        o = by_id[case.id]
        assert o.rc == rc, (case.id, o.rc, o.stderr)
        if rc == 2:
            assert fragment.lower() in o.stderr.lower(), (case.id, o.stderr)
    assert peak_kb < 1024 * 1024


def test_fuzz_fast(seeds, tmp_path):
    """A few hundred seeded mutations of every input kind over the cheap commands, plus
    the table of odd option values."""
    n = int(os.environ.get("RIGIDFOLD_FUZZ_N", "240"))
    cases = fuzzing.make_cases(n, 13, seeds, fast_only=True) + \
        fuzzing.odd_option_cases(seeds)
    outcomes, peak_kb = fuzzing.run_cases(cases, tmp_path / "run")
    assert len(outcomes) == len(cases)
    _assert_contract(outcomes)
    codes = {o.rc for o in outcomes}
    assert 0 in codes and 2 in codes           # the mutations are not all fatal, nor none
    assert peak_kb < 1024 * 1024


@pytest.mark.slow
def test_fuzz_slow(seeds, tmp_path):
    """More than 2,000 cases, fold and design included."""
    cases = fuzzing.make_cases(2100, 7, seeds, fast_only=False)
    outcomes, peak_kb = fuzzing.run_cases(cases, tmp_path / "run")
    assert len(outcomes) == len(cases) >= 2000
    _assert_contract(outcomes)
    assert peak_kb < 1024 * 1024
