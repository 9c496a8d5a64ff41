"""Progress inside a route (issue 18, item 9): a bar on a terminal, a plain line every period in a log.

The routes are the tiny suite's (the two shortest of ``short``) with no traffic and a timeout
of 0.001 s/m + 5 s, so a route is about 50 cheap steps.
"""

from __future__ import annotations

import io
import re

import pytest
from click.testing import CliRunner

from php_cli.cli.main import cli
from php_cli.evaluate import closed_loop as cl
from php_cli.evaluate.suites import load_suite
from php_cli.world.traffic import TrafficConfig
from tests.evaluate.suite_helpers import write_tiny_suite

FAST = cl.EvalConfig(timeout_per_m=0.001, traffic=TrafficConfig(density=0.0), pedestrians=False)
LINE = re.compile(r"^(\S+) (\S+): (\d+) / (\d+) m \((\d+) %\), sim (\d+\.\d) s, (\d+\.\d) steps/s$")


@pytest.fixture(scope="module")
def suite_file(tmp_path_factory):
    return write_tiny_suite(tmp_path_factory.mktemp("suite") / "tiny.json")


@pytest.fixture(scope="module")
def tiny(suite_file):
    return load_suite(str(suite_file))


class Ticks:
    """A wall clock that moves one second each time it is read."""

    def __init__(self) -> None:
        self.now = -1.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


class Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def test_lines_come_every_period_with_route_metres_sim_time_and_rate(tiny):
    # The clock starts at 0 at the first step and reads k after step k, so at period 5 a line comes
    # after steps 5, 10, 15, 20: four lines, at 0.5 s of simulated time apart, the rate over each
    # period (the first one's counts the 4 steps after the start: 0.8 steps/s).
    entry = tiny.routes[0]
    out = Stream(tty=False)
    shown = cl.RouteProgress(entry, bar=False, period=5.0, stream=out, clock=Ticks())
    rec = cl.run_route(entry, cl.AgentSpec("autopilot").make(), FAST, on_step=shown, max_steps=20)
    shown.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 4
    assert "\r" not in out.getvalue()
    for i, line in enumerate(lines):
        m = LINE.match(line)
        assert m, line
        assert (m[1], m[2]) == (entry.id, entry.town)
        assert int(m[4]) == round(rec["length_m"])
        assert float(m[6]) == pytest.approx(0.5 * (i + 1), abs=0.01)  # simulated time after step 5 (i + 1)
        assert float(m[7]) == pytest.approx(0.8 if i == 0 else 1.0)  # steps per wall second over the period
    assert int(LINE.match(lines[-1])[3]) <= rec["outcome"]["progress_m"] + 0.5


def test_a_bar_on_a_terminal_counts_the_routes_metres_and_goes_when_the_route_ends(tiny):
    entry = tiny.routes[0]
    out = Stream(tty=True)
    shown = cl.RouteProgress(entry, bar=True, stream=out)
    cl.run_route(entry, cl.AgentSpec("autopilot").make(), FAST, on_step=shown, max_steps=30)
    bar = shown._bar
    assert 0 < bar.n <= bar.total and bar.total == pytest.approx(entry.length_m, abs=0.2)  # metres
    bar.refresh()  # tqdm draws at most every 0.1 s; these 30 steps may all fall inside one
    shown.close()
    text = out.getvalue()
    assert f"{entry.id}: " in text and f"/{round(entry.length_m)} m [" in text and "steps/s" in text
    assert text.endswith("\r")  # cleared when the route ends: the route's own line comes next
    assert not LINE.search(text)  # no plain lines beside the bar


@pytest.mark.parametrize(
    ("progress", "workers", "tty", "mode"),
    [
        (True, 1, True, "bar"),
        (True, 1, False, "lines"),  # a log file
        (True, 2, True, "lines"),  # two processes' bars on one terminal would overwrite each other
        (False, 1, True, None),
        (False, 2, False, None),
    ],
)
def test_the_mode_follows_the_terminal_and_the_workers(progress, workers, tty, mode):
    assert cl.route_progress_mode(progress, workers, Stream(tty)) == mode


def test_evaluate_prints_lines_in_a_log_and_nothing_with_progress_off(tiny, tmp_path, capsys):
    spec = cl.AgentSpec("autopilot")
    cl.evaluate(tiny, [0], tmp_path / "off", spec=spec, config=FAST, progress=False, progress_period=0.0)
    assert capsys.readouterr().err == ""
    cl.evaluate(tiny, [0], tmp_path / "on", spec=spec, config=FAST, progress=True, progress_period=0.0)
    err = capsys.readouterr().err
    assert "\r" not in err  # captured stderr is no terminal: no bar
    lines = err.splitlines()
    steps = [LINE.match(line) for line in lines[:-1]]
    assert all(steps) and len(steps) >= 10  # period 0: a line after every step but the first
    assert [float(m[6]) for m in steps] == sorted(float(m[6]) for m in steps)
    assert lines[-1].startswith("[1/1]")  # the route's own line when it ends


def test_php_eval_shows_route_progress_on_stderr(suite_file, tmp_path, monkeypatch):
    monkeypatch.setattr(cl, "PROGRESS_PERIOD_S", 0.0)
    args = ["eval", "--agent", "autopilot", "--suite", str(suite_file), "--routes", "0:1", "-o", str(tmp_path / "ev"),
            "--timeout-per-m", "0.001", "--no-pedestrians", "--set", "traffic.density=0"]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert sum(bool(LINE.match(line)) for line in result.stderr.splitlines()) >= 10
    assert len(result.stdout.splitlines()) == 1  # results on stdout, progress on stderr
