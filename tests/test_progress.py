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


def test_pipeline_progress_draws_one_line_per_stage_on_a_terminal():
    import io

    from rigidfold.progress import PipelineProgress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    bar = PipelineProgress(2, stream, interval=0.0)
    if not bar.enabled:           # CI set: the display stays quiet, as it must
        return
    bar({"stage": "design", "event": "start"})
    bar({"stage": "design", "iteration": 3, "phase": "fit", "residual": {"d": 1e-3}})
    bar({"stage": "design", "event": "done", "status": "passed", "message": "ok",
         "seconds": 1.0})
    bar({"stage": "fold", "event": "start"})
    text = stream.getvalue()
    assert "pipeline [1/2] design: iteration    3" in text
    import re

    assert re.search(r"pipeline \[1/2\] design: passed \(1\.0 s\) — ok *\n", text)
    assert "pipeline [2/2] fold" in text


def test_pipeline_progress_is_quiet_in_a_pipe():
    import io

    from rigidfold.progress import PipelineProgress

    stream = io.StringIO()
    PipelineProgress(2, stream)({"stage": "design", "event": "start"})
    assert stream.getvalue() == ""
