"""Every output under faults (issue 17): non-regular paths, full disks, I/O errors, full stdout.

Each output command is run on a path that exists and is not a regular file,
on a full filesystem (a small tmpfs where one can be mounted), with an I/O
error injected at the fsync or the rename, and past a file size limit
(``ulimit -f``).  Each time: exit code 1, one line naming the output, the
path left as it was, no temporary file left behind.
"""

from __future__ import annotations

import errno
import os
import socket
import stat
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import _main, app
from cvatool.contract import Log
from cvatool.errors import LogError

runner = CliRunner()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A learnable log (valid actions, rewards), its ball model, and a small log."""
    from conftest import build_log

    folder = tmp_path_factory.mktemp("inputs")
    table = build_log(rows=1500, episodes=1).table
    actions = np.array([(1, 0), (1, 1), (1, -1), (0, 0), (-1, 0), (-1, 1), (-1, -1)], float)
    pick = actions[np.random.default_rng(0).integers(0, 7, len(table))]
    table["u.v"], table["u.phi"] = pick[:, 0], pick[:, 1]  # the sim's 7 actions
    log = folder / "run.parquet"
    io.write_log(Log(table=table), log)
    res = runner.invoke(
        app,
        ["identify", str(log), "--procedure", "aic", "--l-max", "2", "-o", str(folder / "models")],
    )
    assert res.exit_code == 0, res.output
    return {"log": log, "model": folder / "models" / "ball.json", "models": folder / "models"}


Case = Callable[[dict[str, Path], Path], list[str]]
CASES: dict[str, tuple[str, Case]] = {
    # name: (output file name, the command writing it)
    "convert-parquet": ("out.parquet", lambda i, o: ["convert", str(i["log"]), str(o)]),
    "convert-mcap": ("out.mcap", lambda i, o: ["convert", str(i["log"]), str(o)]),
    "sim-parquet": ("sim.parquet", lambda i, o: ["sim", "--steps", "60", "-o", str(o)]),
    "sim-mcap": ("sim.mcap", lambda i, o: ["sim", "--steps", "60", "-o", str(o)]),
    "identify": (
        "ball.json",
        lambda i, o: [
            "identify",
            str(i["log"]),
            "--procedure",
            "aic",
            "--l-max",
            "2",
            "-o",
            str(o.parent),
        ],
    ),
    "learn-offline": (
        "q.parquet",
        lambda i, o: ["learn", "--offline", str(i["log"]), "--state", "current", "-o", str(o)],
    ),
    "learn-online": (
        "q.parquet",
        lambda i, o: [
            "learn",
            "--task",
            "pass",
            "--models",
            str(i["models"]),
            "--agents",
            "ball",
            "--episodes",
            "1",
            "-o",
            str(o),
        ],
    ),
    "predict-csv": (
        "p.csv",
        lambda i, o: ["predict", str(i["model"]), str(i["log"]), "-o", str(o)],
    ),
    "predict-parquet": (
        "p.parquet",
        lambda i, o: ["predict", str(i["model"]), str(i["log"]), "-o", str(o)],
    ),
    "predict-jsonl": (
        "p.jsonl",
        lambda i, o: ["predict", str(i["model"]), str(i["log"]), "-o", str(o)],
    ),
    "predict-plot": (
        "p.png",
        lambda i, o: ["predict", str(i["model"]), str(i["log"]), "--plot", str(o)],
    ),
    "classify-table": ("c.csv", lambda i, o: ["classify", str(i["model"]), "-o", str(o)]),
    "classify-plot": ("c.svg", lambda i, o: ["classify", str(i["model"]), "--plot-file", str(o)]),
}


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.name.endswith(".tmp"))


def _fails_cleanly(args: list[str], out: Path, problem: str) -> None:
    res = runner.invoke(app, args)
    assert res.exit_code == 1, (args, res.output)
    assert res.stderr == f"cvatool: error: {out}: {problem}\n", args
    assert "Traceback" not in res.output


def _special(path: Path, kind: str) -> Iterator[None]:
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    elif kind == "device":
        if os.geteuid() != 0:
            pytest.skip("making a device node needs root")
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 3))  # like /dev/null
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.bind(str(path))
        try:
            yield
        finally:
            sock.close()
        return
    yield


KIND_NAMES = {
    "fifo": "a FIFO",
    "folder": "a folder",
    "device": "a character device",
    "socket": "a socket",
}
KIND_TESTS = {
    "fifo": stat.S_ISFIFO,
    "folder": stat.S_ISDIR,
    "device": stat.S_ISCHR,
    "socket": stat.S_ISSOCK,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_an_output_that_is_a_fifo_is_refused_and_left_alone(tmp_path, inputs, case) -> None:
    name, build = CASES[case]
    out = tmp_path / name
    for _ in _special(out, "fifo"):
        _fails_cleanly(
            build(inputs, out), out, "is a FIFO, not a regular file: refusing to replace it"
        )
    assert stat.S_ISFIFO(os.lstat(out).st_mode)
    assert _temporaries(tmp_path) == []


@pytest.mark.parametrize("kind", sorted(KIND_NAMES))
@pytest.mark.parametrize("case", ["convert-mcap", "learn-offline", "predict-csv"])
def test_an_output_that_is_not_a_regular_file_is_refused(tmp_path, inputs, case, kind) -> None:
    name, build = CASES[case]
    out = tmp_path / name
    for _ in _special(out, kind):
        _fails_cleanly(
            build(inputs, out),
            out,
            f"is {KIND_NAMES[kind]}, not a regular file: refusing to replace it",
        )
        assert KIND_TESTS[kind](os.lstat(out).st_mode)
    assert _temporaries(tmp_path) == []


def test_library_writers_refuse_a_device_too(tmp_path) -> None:
    if os.geteuid() != 0:
        pytest.skip("making a device node needs root")
    dev = tmp_path / "full.parquet"
    os.mknod(dev, stat.S_IFCHR | 0o600, os.makedev(1, 7))  # like /dev/full
    with pytest.raises(LogError, match="is a character device, not a regular file"):
        with io.atomic_output(dev) as tmp:
            tmp.write_bytes(b"x")
    assert stat.S_ISCHR(os.lstat(dev).st_mode) and _temporaries(tmp_path) == []


# -- temporary files and durability ---------------------------------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid  # gone, and (for a while) not reused: pids grow until they wrap


def test_a_later_write_removes_the_temporaries_of_killed_writers(tmp_path, inputs) -> None:
    from cvatool.io._atomic import _host

    out = tmp_path / "out.mcap"
    host = _host()
    dead = _dead_pid()
    stale = tmp_path / f".out.mcap.{dead}@{host}.abc123.tmp"
    live = tmp_path / f".out.mcap.{os.getppid()}@{host}.def456.tmp"  # a running process
    other_host = tmp_path / f".out.mcap.{dead}@elsewhere-{host}.ghi789.tmp"
    other_target = tmp_path / f".other.mcap.{dead}@{host}.jkl012.tmp"
    for p in (stale, live, other_host, other_target):
        p.write_bytes(b"partial")
    res = runner.invoke(app, ["convert", str(inputs["log"]), str(out)])
    assert res.exit_code == 0, res.output
    assert not stale.exists()
    assert live.exists() and other_host.exists() and other_target.exists()
    assert len(io.read_log(out).table) == 1500


def test_the_temporary_of_a_zombie_writer_is_stale(tmp_path) -> None:
    """A writer killed with its parent stays a zombie until init reaps it: it writes no more."""
    from cvatool.io._atomic import _alive, _host, remove_stale_temporaries

    if not Path("/proc/self/stat").exists():
        pytest.skip("needs /proc to tell a zombie")
    proc = subprocess.Popen([sys.executable, "-c", "pass"])  # ends; not reaped until wait()
    try:
        stat_file = Path(f"/proc/{proc.pid}/stat")
        deadline = time.monotonic() + 60
        while stat_file.read_bytes().rsplit(b")", 1)[1].split()[0] != b"Z":  # wait for the event
            assert time.monotonic() < deadline, "the child never ended"
            time.sleep(0.001)
        os.kill(proc.pid, 0)  # still there for kill(pid, 0) ...
        assert not _alive(proc.pid)  # ... yet not alive
        stale = tmp_path / f".out.mcap.{proc.pid}@{_host()}.abc123.tmp"
        stale.write_bytes(b"partial")
        assert remove_stale_temporaries(tmp_path / "out.mcap") == [stale]
        assert _alive(os.getpid())
    finally:
        proc.wait()


def test_the_file_and_its_folder_are_flushed_around_the_rename(tmp_path, monkeypatch) -> None:
    events: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(src: str | Path, dst: str | Path) -> None:
        events.append(("replace", str(dst)))
        real_replace(src, dst)

    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to name the descriptors")
    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    target = tmp_path / "x.json"
    io.write_json_atomic(target, {"a": 1})
    kinds = [e[0] for e in events]
    assert kinds == ["fsync", "replace", "fsync"], events
    assert events[0][1].endswith(".tmp") and Path(events[0][1]).parent == tmp_path
    assert events[1][1] == str(target) and events[2][1] == str(tmp_path)


# -- full disk, I/O errors, file size limit ---------------------------------------------------


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 1 MiB tmpfs filled up (root only; skips where mounting is not allowed)."""
    mount = tmp_path / "full"
    mount.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
        capture_output=True,
        check=False,
    )
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.decode().strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def _fill(folder: Path, leave: int = 0) -> None:
    """Fill the filesystem of ``folder``, leaving about ``leave`` bytes."""
    with open(folder / "filler", "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError as err:
            assert err.errno == errno.ENOSPC
    if leave:
        size = (folder / "filler").stat().st_size
        os.truncate(folder / "filler", max(size - leave, 0))


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_full_disk_fails_every_output_cleanly(full_disk, inputs, case) -> None:
    name, build = CASES[case]
    out = full_disk / name
    before = b"the previous content"
    out.write_bytes(before)
    if case == "identify":
        out.parent.joinpath("ball.json").write_bytes(before)
    _fill(full_disk, leave=4096 if case.endswith("mcap") else 0)
    _fails_cleanly(build(inputs, out), out, "cannot write: No space left on device")
    assert out.read_bytes() == before
    assert _temporaries(full_disk) == []


@pytest.mark.parametrize("where", ["fsync", "replace"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_an_io_error_fails_every_output_cleanly(tmp_path, inputs, monkeypatch, case, where) -> None:
    name, build = CASES[case]
    out = tmp_path / name
    before = b"the previous content"
    out.write_bytes(before)

    def broken(*args: object) -> None:
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(os, where, broken)
    _fails_cleanly(build(inputs, out), out, "cannot write: Input/output error")
    monkeypatch.undo()
    assert out.read_bytes() == before
    assert _temporaries(tmp_path) == []


def _limited(limit: int) -> Callable[[], None]:
    def set_limit() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return set_limit


@pytest.mark.parametrize("case", ["convert-parquet", "convert-mcap", "sim-parquet"])
def test_a_file_size_limit_fails_the_output_cleanly(tmp_path, inputs, case) -> None:
    """``ulimit -f``: the kernel refuses the C++ and the Python writers alike (EFBIG)."""
    name, build = CASES[case]
    out = tmp_path / name
    args = build(inputs, out)
    if args[0] == "sim":
        args[2] = "1000"  # steps: a log larger than the limit
    proc = subprocess.run(
        [sys.executable, "-m", "cvatool", *args],
        capture_output=True,
        text=True,
        preexec_fn=_limited(16384),
        check=False,
        env={**os.environ, "TTY_COMPATIBLE": "0"},
    )
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr == f"cvatool: error: {out}: cannot write: File too large\n"
    assert not out.exists() and _temporaries(tmp_path) == []


# -- standard output --------------------------------------------------------------------------


def _in_process(args: list[str], monkeypatch: pytest.MonkeyPatch, stdout: object) -> int:
    """Run the console script's ``main`` here (its signal handlers left out), stdout replaced."""
    monkeypatch.setattr(_main, "install_signal_handlers", lambda: None)
    monkeypatch.setattr(sys, "stdout", stdout)
    with pytest.raises(SystemExit) as exit_:
        _main.main(args)
    code = exit_.value.code
    return code if isinstance(code, int) else 1


STDOUT_CASES: dict[str, Case] = {
    "inspect": lambda i, o: ["inspect", str(i["log"])],
    "inspect-json": lambda i, o: ["inspect", "--json", str(i["log"])],
    "identify-json": lambda i, o: [
        "identify",
        str(i["log"]),
        "--procedure",
        "aic",
        "--l-max",
        "2",
        "--json",
    ],
    "identify-table": lambda i, o: [
        "identify",
        str(i["log"]),
        "--procedure",
        "aic",
        "--l-max",
        "2",
    ],
    "sim": lambda i, o: ["sim", "--steps", "60", "-o", "-"],
    "convert": lambda i, o: ["convert", str(i["log"]), "-"],
    "classify-json": lambda i, o: ["classify", str(i["model"]), "--json"],
    "predict": lambda i, o: ["predict", str(i["model"]), str(i["log"])],
    "learn-json": lambda i, o: [
        "learn",
        "--offline",
        str(i["log"]),
        "--state",
        "current",
        "--json",
        "-o",
        str(o),
    ],
}


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("case", sorted(STDOUT_CASES))
def test_a_full_stdout_is_one_line_and_exit_1(tmp_path, inputs, monkeypatch, capsys, case) -> None:
    with open("/dev/full", "w") as full:
        code = _in_process(STDOUT_CASES[case](inputs, tmp_path / "q.parquet"), monkeypatch, full)
    err = capsys.readouterr().err
    assert code == 1
    assert err.splitlines()[-1] == "cvatool: error: <stdout>: cannot write: No space left on device"
    assert "Traceback" not in err and err.count("\n") == 1, err


class _BrokenStream:
    """A text stream whose every write fails with EIO (a disk that went away)."""

    encoding = "utf-8"

    def write(self, text: str) -> int:
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False

    @property
    def buffer(self) -> _BrokenStream:
        return self


def test_an_io_error_on_stdout_is_one_line(inputs, monkeypatch, capsys) -> None:
    code = _in_process(["inspect", "--json", str(inputs["log"])], monkeypatch, _BrokenStream())
    assert code == 1
    assert capsys.readouterr().err == "cvatool: error: <stdout>: cannot write: Input/output error\n"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_stdout_in_a_real_process(inputs) -> None:
    with open("/dev/full", "wb") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "cvatool", "inspect", str(inputs["log"])],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )
    assert proc.returncode == 1
    assert proc.stderr == "cvatool: error: <stdout>: cannot write: No space left on device\n"


def test_a_closed_pipe_ends_quietly_like_coreutils(tmp_path) -> None:
    import signal

    # 3000 steps: about 190 kB of Parquet, more than a pipe holds (64 kB)
    proc = subprocess.Popen(
        [sys.executable, "-m", "cvatool", "sim", "--steps", "3000", "-o", "-"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.read(4) == b"PAR1"  # the output has begun: now `| head -c 4` closes
    proc.stdout.close()
    assert proc.wait(timeout=120) == -signal.SIGPIPE  # the shell shows 141, as for `yes | head`
    assert proc.stderr.read() == b""


# -- usage errors and --debug -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "message", "command"),
    [
        (["identify", "--bogus"], "No such option: --bogus", "cvatool identify"),
        (
            ["identify", "x.parquet", "--l-max", "many"],
            "Invalid value for '--l-max'",
            "cvatool identify",
        ),
        (["convert", "only-one"], "Missing argument 'OUT'.", "cvatool convert"),
        (["no-such-command"], "No such command 'no-such-command'.", "cvatool"),
    ],
)
def test_a_usage_error_is_one_line_and_a_hint(monkeypatch, capsys, args, message, command) -> None:
    code = _in_process(args, monkeypatch, sys.stdout)
    out = capsys.readouterr()
    assert code == 2
    lines = out.err.splitlines()
    assert len(lines) == 2, out.err
    assert lines[0].startswith("cvatool: error: ") and message in lines[0]
    assert lines[1] == f"cvatool: hint: run '{command} --help' for the usage"
    assert out.out == ""


DEBUG_CASES: list[list[str]] = [
    ["inspect", "missing.parquet"],
    ["convert", "missing.parquet", "x.parquet"],
    ["identify", "missing.parquet"],
    ["classify", "missing.parquet"],
    ["predict", "missing.json", "missing.parquet"],
    ["sim", "--set", "no.such=1", "-o", "x.parquet"],
    ["learn", "--offline", "missing.parquet", "--state", "current"],
    ["evaluate", "--policy", "missing.parquet", "--episodes", "1"],
    ["reproduce", "tables", "--set", "no.such=1"],
    ["reproduce", "learning", "--work-dir", "a-file", "--episodes", "1"],
]


@pytest.mark.parametrize("args", DEBUG_CASES, ids=lambda a: " ".join(a[:2]))
def test_debug_shows_a_traceback_for_every_command(tmp_path, monkeypatch, capsys, args) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file").write_text("not a folder")
    plain = _in_process(args, monkeypatch, sys.stdout)
    first = capsys.readouterr().err
    assert plain in (1, 2) and "Traceback" not in first and first.startswith("cvatool: error:")
    monkeypatch.setattr(_main, "install_signal_handlers", lambda: None)
    try:
        _main.main(["--debug", *args])
    except SystemExit as exit_:  # a batch command printed the item's traceback and went on
        assert exit_.code in (1, 2)
        assert "Traceback (most recent call last)" in capsys.readouterr().err
    except Exception as err:  # noqa: BLE001 - uncaught: the interpreter prints its traceback
        assert err.__traceback__ is not None
    else:
        raise AssertionError(f"--debug {args} exited 0")


def test_debug_prints_the_traceback_in_a_real_process(tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "cvatool", "--debug", "identify", str(tmp_path / "missing.parquet")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    assert "Traceback (most recent call last)" in proc.stderr
    missing = tmp_path / "missing.parquet"
    assert proc.stderr.rstrip().endswith(f"cvatool: error: {missing}: no such file")
