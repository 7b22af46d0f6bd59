"""Ctrl-C, SIGTERM and kill -9 at start-up, mid-run and while the process pool starts (issue 17).

Every wait here is on an event seen from outside the process, never on a
fixed sleep, so that a loaded machine only makes the tests slower:

- the handlers are installed: ``/proc/PID/status`` shows SIGTERM caught
  (Python itself never catches SIGTERM; :func:`cvatool.cli._main.main` does,
  before it imports typer and the commands);
- the process has used a given amount of CPU time (``/proc/PID/stat``): a
  point of its progress whatever the load;
- a temporary output file appears (the write has begun);
- the pool's worker processes exist (``/proc/PID/task/PID/children``).

The random points are drawn from a seeded generator; each must give the
same outcome wherever it lands.  The matrices of random points are marked
``slow`` (``make test-signals`` runs them); one point of each kind stays in
``make test``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cvatool import io
from cvatool.contract import Log

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/status").exists(), reason="the events are read from Linux /proc"
)

CVATOOL = Path(sys.executable).with_name("cvatool")
ENTRY = [str(CVATOOL)] if CVATOOL.exists() else [sys.executable, "-m", "cvatool"]
TIMEOUT = 300.0
"""Seconds any one wait may take on a loaded machine before the test fails."""
INTERRUPTED = "cvatool: error: interrupted\n"


def _default_signals() -> None:
    """In the child: SIGINT at its default even if this suite runs as a background job."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def spawn(args: list[str], *, cwd: Path | None = None) -> subprocess.Popen[str]:
    """Start ``cvatool ARGS`` in a session of its own (its process group is its own)."""
    return subprocess.Popen(
        [*ENTRY, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        start_new_session=True,
        preexec_fn=_default_signals,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )


def wait_for(what: str, proc: subprocess.Popen[str], event: Callable[[], bool]) -> bool:
    """Poll ``event`` until it holds (True) or the process ended first (False)."""
    deadline = time.monotonic() + TIMEOUT
    while not event():
        if proc.poll() is not None:
            return event()
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.001)  # a poll interval, not a wait for time to pass
    return True


def _status(pid: int, key: str) -> str | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return line.split()[1]
    except OSError:
        return None
    return None


def handlers_installed(pid: int) -> bool:
    """SIGTERM is caught: cvatool's main has installed its handlers."""
    caught = _status(pid, "SigCgt")
    return caught is not None and bool(int(caught, 16) >> (signal.SIGTERM - 1) & 1)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of the process so far (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []


def temporaries(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.name.endswith(".tmp"))


def finish(proc: subprocess.Popen[str]) -> tuple[int, str]:
    _, err = proc.communicate(timeout=TIMEOUT)
    return proc.returncode, err


def _points(seed: int, count: int, top: float) -> list[float]:
    """``count`` CPU-time points in ``[0, top)`` seconds, seeded."""
    return sorted(np.random.default_rng(seed).uniform(0.0, top, count).round(3).tolist())


@pytest.fixture(scope="module")
def big_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 50 000-row Parquet log: its conversion to MCAP writes for about a second."""
    from conftest import build_log

    path = tmp_path_factory.mktemp("big") / "big.parquet"
    io.write_log(build_log(rows=50_000, episodes=4), path)
    return path


@pytest.fixture(scope="module")
def small_logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Eight small logs for a batch identification."""
    from conftest import build_log

    folder = tmp_path_factory.mktemp("batch")
    paths = []
    for i in range(8):
        path = folder / f"run{i}.parquet"
        io.write_log(build_log(rows=3000, episodes=1, seed=i), path)
        paths.append(path)
    return paths


# -- SIGINT and SIGTERM ---------------------------------------------------------------------


LONG_SIM = ["sim", "--steps", "2000000", "--seed", "0"]
"""A simulation that runs far longer than any test waits (it is always interrupted)."""


def _interrupt_sim_at(tmp_path: Path, cpu: float, sig: int = signal.SIGINT) -> tuple[int, str]:
    out = tmp_path / "sim.parquet"
    proc = spawn([*LONG_SIM, "-o", str(out)])
    assert wait_for("the handlers", proc, lambda: handlers_installed(proc.pid))
    assert wait_for(f"{cpu} s of CPU", proc, lambda: cpu_seconds(proc.pid) >= cpu)
    proc.send_signal(sig)
    code, err = finish(proc)
    assert not out.exists() and temporaries(tmp_path) == []
    return code, err


def test_sigint_as_start_up_begins_is_130_and_one_line(tmp_path: Path) -> None:
    # right after the handlers: typer and the commands are being imported
    assert _interrupt_sim_at(tmp_path, 0.0) == (130, INTERRUPTED)


@pytest.mark.slow
@pytest.mark.parametrize("cpu", _points(17, 8, 1.2))
def test_sigint_at_random_points_of_start_up_and_run(tmp_path: Path, cpu: float) -> None:
    assert _interrupt_sim_at(tmp_path, cpu) == (130, INTERRUPTED)


def test_sigterm_is_143_and_one_line(tmp_path: Path) -> None:
    assert _interrupt_sim_at(tmp_path, 0.3, signal.SIGTERM) == (143, "cvatool: error: terminated\n")


def test_sigint_mid_write_keeps_the_previous_output(tmp_path: Path, big_log: Path) -> None:
    out = tmp_path / "out.mcap"
    out.write_bytes(b"the previous output")
    proc = spawn(["convert", str(big_log), str(out)])
    assert wait_for("the temporary file", proc, lambda: bool(temporaries(tmp_path))), (
        "the conversion ended before its temporary file was seen"
    )
    proc.send_signal(signal.SIGINT)
    assert finish(proc) == (130, INTERRUPTED)
    assert out.read_bytes() == b"the previous output"
    assert temporaries(tmp_path) == []


def _batch(small_logs: list[Path], out: Path) -> list[str]:
    return ["identify", *map(str, small_logs), "--procedure", "aic", "--jobs", "2", "-o", str(out)]


def _check_batch_outputs(out: Path, tmp_path: Path) -> None:
    assert temporaries(tmp_path) == []
    for model in out.rglob("*.json"):
        json.loads(model.read_text())  # every model that exists is complete


@pytest.mark.parametrize("to_group", [False, True], ids=["kill -INT pid", "Ctrl-C (group)"])
def test_sigint_while_the_pool_starts(
    tmp_path: Path, small_logs: list[Path], to_group: bool
) -> None:
    out = tmp_path / "models"
    proc = spawn(_batch(small_logs, out))
    assert wait_for("the first worker", proc, lambda: bool(children(proc.pid)))
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    # never swallowed: the exit code is 130 even if all the work got done meanwhile,
    # and a worker started before its initializer ran prints nothing
    assert finish(proc) == (130, INTERRUPTED)
    _check_batch_outputs(out, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("cpu", _points(23, 6, 0.3))
def test_sigint_at_random_points_around_the_pool_start(
    tmp_path: Path, small_logs: list[Path], cpu: float
) -> None:
    out = tmp_path / "models"
    proc = spawn(_batch(small_logs, out))
    assert wait_for("the first worker", proc, lambda: bool(children(proc.pid)))
    start = cpu_seconds(proc.pid)
    wait_for(f"{cpu} s more CPU", proc, lambda: cpu_seconds(proc.pid) >= start + cpu)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    code, err = finish(proc)
    if code == 0:  # the batch ended before the signal was sent: nothing was interrupted
        assert err == ""
    else:
        assert (code, err) == (130, INTERRUPTED)
    _check_batch_outputs(out, tmp_path)


# -- kill -9 --------------------------------------------------------------------------------


def _kill_group(proc: subprocess.Popen[str]) -> None:
    """kill -9 the command and its workers (the whole process group), then reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=TIMEOUT)
    deadline = time.monotonic() + TIMEOUT  # the workers, reparented, die too
    while _group_alive(proc.pid):
        assert time.monotonic() < deadline, "workers outlived kill -9"
        time.sleep(0.001)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # zombies of the group count as gone
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                return True
    return False


def _stopped_mid_write(args: list[str], folder: Path) -> subprocess.Popen[str] | None:
    """Start ``args``; stop it (SIGSTOP) as soon as a temporary file is there; None if it ended."""
    proc = spawn(args)
    if not wait_for("a temporary file", proc, lambda: bool(temporaries(folder))):
        finish(proc)
        return None
    os.killpg(proc.pid, signal.SIGSTOP)
    if not temporaries(folder):  # renamed between the look and the stop: not mid-write
        _kill_group(proc)
        return None
    return proc


Check = Callable[[Path], None]


def _read_log(path: Path) -> None:
    assert len(io.read_log(path).table) > 0


def _read_model(path: Path) -> None:
    assert io.read_model(path).n >= 1


def _read_qtable(path: Path) -> None:
    from cvatool.rl.qtable import read_qtable

    assert read_qtable(path) is not None


@pytest.fixture(scope="module")
def learn_inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A log of the sim's actions with rewards, for offline learning."""
    from conftest import build_log

    folder = tmp_path_factory.mktemp("learn")
    table = build_log(rows=20_000, episodes=20).table
    actions = np.array([(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)], float)
    pick = actions[np.random.default_rng(0).integers(0, 7, len(table))]
    table["u.v"], table["u.phi"] = pick[:, 0], pick[:, 1]
    log = folder / "learn.parquet"
    io.write_log(Log(table=pd.DataFrame(table)), log)
    return log, folder


def _kill_cases(
    big_log: Path, small_logs: list[Path], learn_log: Path, tmp: Path
) -> dict[str, tuple[list[str], Path, Check]]:
    return {
        "convert": (["convert", str(big_log), str(tmp / "out.mcap")], tmp / "out.mcap", _read_log),
        "sim": (
            ["sim", "--steps", "2000", "--seed", "1", "-o", str(tmp / "sim.mcap")],
            tmp / "sim.mcap",
            _read_log,
        ),
        "identify": (
            _batch(small_logs, tmp / "models"),
            tmp / "models" / small_logs[-1].stem / "ball.json",
            _read_model,
        ),
        "learn": (
            [
                "learn",
                "--offline",
                str(learn_log),
                "--state",
                "current",
                "-o",
                str(tmp / "q.parquet"),
            ],
            tmp / "q.parquet",
            _read_qtable,
        ),
    }


KILL_CASES = ["convert", "sim", "identify", "learn"]


def _rerun_cleans_up(args: list[str], target: Path, check: Check, tmp_path: Path) -> None:
    rerun = subprocess.run(
        [*ENTRY, *args],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )
    assert rerun.returncode == 0, rerun.stderr
    check(target)
    left = temporaries(tmp_path)
    assert left == [], f"a killed writer's temporary file survived the rerun: {_who(left)}"


def _who(paths: list[Path]) -> list[str]:
    """Each leftover temporary file with the state of the process its name gives (diagnostics)."""
    out = []
    for p in paths:
        pid = p.name.rsplit(".", 3)[-3].split("@")[0] if p.name.count(".") >= 3 else ""
        status = Path(f"/proc/{pid}/status")
        state = "gone"
        if pid.isdigit() and status.exists():
            lines = status.read_text().splitlines()
            state = "; ".join(x for x in lines if x.startswith(("Name:", "State:", "PPid:")))
        out.append(f"{p.relative_to(p.parents[1])} (pid {pid}: {state})")
    return out


def test_kill_9_mid_write_leaves_no_output_and_the_next_run_no_temporary(
    tmp_path: Path, big_log: Path
) -> None:
    """Stopped (SIGSTOP) while its temporary file is there, then kill -9: the write is cut."""
    args = ["convert", str(big_log), str(tmp_path / "out.mcap")]
    for _attempt in range(3):  # a retry only if the write ended between a look and SIGSTOP
        proc = _stopped_mid_write(args, tmp_path)
        if proc is not None:
            break
        (tmp_path / "out.mcap").unlink(missing_ok=True)
    else:
        pytest.fail("the conversion was never caught writing in 3 runs")
    left = temporaries(tmp_path)
    _kill_group(proc)
    assert left and temporaries(tmp_path) == left  # kill -9: nothing could clean up
    assert not (tmp_path / "out.mcap").exists()
    _rerun_cleans_up(args, tmp_path / "out.mcap", _read_log, tmp_path)


@pytest.mark.parametrize(
    "case",
    [
        pytest.param("convert", marks=pytest.mark.slow),
        pytest.param("sim", marks=pytest.mark.slow),
        "identify",
        "learn",
    ],
)
def test_kill_9_during_the_work(
    tmp_path: Path,
    big_log: Path,
    small_logs: list[Path],
    learn_inputs: tuple[Path, Path],
    case: str,
) -> None:
    """kill -9 once the command has used 0.6 s of CPU (start-up is over, the work under way)."""
    args, target, check = _kill_cases(big_log, small_logs, learn_inputs[0], tmp_path)[case]
    proc = spawn(args)
    wait_for("0.6 s of CPU", proc, lambda: cpu_seconds(proc.pid) >= 0.6)
    _kill_group(proc)
    if target.exists():
        check(target)  # absent or complete, never partial
    _rerun_cleans_up(args, target, check, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("cpu", _points(29, 3, 2.0))
@pytest.mark.parametrize("case", KILL_CASES)
def test_kill_9_at_random_points(
    tmp_path: Path,
    big_log: Path,
    small_logs: list[Path],
    learn_inputs: tuple[Path, Path],
    case: str,
    cpu: float,
) -> None:
    args, target, check = _kill_cases(big_log, small_logs, learn_inputs[0], tmp_path)[case]
    proc = spawn(args)
    wait_for(f"{cpu} s of CPU", proc, lambda: cpu_seconds(proc.pid) >= cpu)
    _kill_group(proc)
    if target.exists():
        check(target)  # absent or complete, never partial
    _rerun_cleans_up(args, target, check, tmp_path)
