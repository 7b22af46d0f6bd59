"""Progress of long work: the library's reading hook, and the CLI's bar (stderr, terminal only)."""

from __future__ import annotations

import os
import select
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app


def _log(tmp_path: Path, make_log, suffix: str) -> Path:
    path = tmp_path / f"log{suffix}"
    io.write_log(make_log(rows=3000, episodes=3), path)
    return path


def test_parquet_reading_reports_rows_up_to_the_footer_count(tmp_path, make_log) -> None:
    path = _log(tmp_path, make_log, ".parquet")
    seen: list[tuple[str, float, float | None]] = []
    with io.reading_progress(lambda *a: seen.append(a)):
        batches = list(io.iter_batches(path, chunk_rows=700))
    assert [s[1] for s in seen] == [700, 1400, 2100, 2800, 3000]
    assert {s[0] for s in seen} == {str(path)} and {s[2] for s in seen} == {3000}
    assert sum(b.num_rows for b in batches) == 3000
    seen.clear()
    with io.reading_progress(lambda *a: seen.append(a)):
        io.summarize(path, chunk_rows=1000)
        io.read_log(path)
    assert [s[1] for s in seen] == [1000, 2000, 3000, 3000]
    seen.clear()
    list(io.iter_batches(path))  # no hook outside the block
    assert seen == []


def test_mcap_reading_reports_bytes_up_to_the_file_size(tmp_path, make_log) -> None:
    path = _log(tmp_path, make_log, ".mcap")
    seen: list[tuple[str, float, float | None]] = []
    with io.reading_progress(lambda *a: seen.append(a)):
        io.read_log(path)
    size = path.stat().st_size
    done = [s[1] for s in seen]
    assert seen and {s[2] for s in seen} == {size}
    assert done == sorted(done) and 0 < done[-1] <= size


def test_no_bar_off_a_terminal(tmp_path, make_log) -> None:
    path = _log(tmp_path, make_log, ".mcap")
    r = CliRunner().invoke(app, ["inspect", str(path), "--json"])
    assert r.exit_code == 0 and r.stderr == ""


def _console_script() -> str:
    script = Path(sys.executable).with_name("cvatool")
    if not script.exists():
        pytest.skip("the cvatool console script is not installed beside this interpreter")
    return str(script)


def _stderr_on_a_terminal(args: list[str]) -> tuple[int, bytes, bytes]:
    """Run the CLI with stderr on a pseudo-terminal of 80 x 24; return (code, stdout, stderr)."""
    import fcntl
    import struct
    import termios

    primary, secondary = os.openpty()
    fcntl.ioctl(secondary, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    env = {k: v for k, v in os.environ.items() if k not in ("TTY_COMPATIBLE", "FORCE_COLOR")}
    proc = subprocess.Popen(
        [_console_script(), *args], stdout=subprocess.PIPE, stderr=secondary, env=env
    )
    os.close(secondary)
    err = b""
    try:
        while True:
            ready = select.select([primary], [], [], 0.5)[0]
            if ready:
                try:
                    chunk = os.read(primary, 65536)
                except OSError:  # the terminal closed with the process
                    break
                if not chunk:
                    break
                err += chunk
            elif proc.poll() is not None:
                break
        out = proc.stdout.read() if proc.stdout else b""
        proc.wait(timeout=120)
    finally:
        os.close(primary)
    return proc.returncode, out, err


@pytest.mark.skipif(not hasattr(os, "openpty"), reason="needs a pseudo-terminal")
def test_one_log_shows_a_reading_bar_on_a_terminal(tmp_path, make_log) -> None:
    path = _log(tmp_path, make_log, ".parquet")
    code, out, err = _stderr_on_a_terminal(["inspect", str(path), "--json"])
    assert code == 0 and out.startswith(b'{"log"')
    assert f"reading {path.name}".encode() in err and b"100%" in err
    code, out, err = _stderr_on_a_terminal(
        ["evaluate", "--policy", "scripted", "--task", "shoot", "--episodes", "40", "--json"]
    )
    assert code == 0 and b"evaluating (episodes)" in err and b"40/40" in err
