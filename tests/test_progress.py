import io

from rigidfold.progress import TerminalProgress


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


RECORD = {"iteration": 3, "phase": "newton", "residual": {"developability": 2.5e-4},
          "fitness": 1.25}


def test_draws_one_line_on_a_terminal(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    tty = FakeTerminal()
    with TerminalProgress("design", tty, interval=0.0) as bar:
        bar(RECORD)
        bar({**RECORD, "iteration": 4})
    out = tty.getvalue()
    assert out.count("\r") == 2 and out.endswith("\n")
    assert "iteration    4" in out and "2.500e-04" in out


def test_quiet_in_pipes_and_ci(monkeypatch):
    pipe = io.StringIO()
    with TerminalProgress("design", pipe, interval=0.0) as bar:
        bar(RECORD)
    assert pipe.getvalue() == ""
    monkeypatch.setenv("CI", "true")
    tty = FakeTerminal()
    with TerminalProgress("design", tty, interval=0.0) as bar:
        bar(RECORD)
    assert tty.getvalue() == ""
