"""Start-up stays light: the CLI and --help import no numerical or table library.

The time itself is measured in bench/bench_startup.py (never in a test);
here the modules that ``import cvatool.cli`` and ``cvatool --help`` load are
checked, in a fresh interpreter each.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("pandas", "pyarrow", "scipy", "numpy", "matplotlib", "mcap")


def _loaded(code: str) -> set[str]:
    probe = code + "\nimport sys\nprint(' '.join(sorted(m for m in sys.modules if '.' not in m)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


@pytest.mark.parametrize(
    "code",
    [
        "import cvatool.cli",
        "import cvatool, cvatool.ident, cvatool.classify, cvatool.rl, cvatool.jobs",
        "import sys\nfrom cvatool.cli import main\nsys.argv = ['cvatool', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass",
        "import sys\nfrom cvatool.cli import main\nsys.argv = ['cvatool', 'identify', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass",
    ],
)
def test_no_heavy_library_before_a_command_needs_it(code: str) -> None:
    assert not _loaded(code) & set(HEAVY)


def test_identify_of_a_parquet_log_loads_neither_pandas_nor_scipy(tmp_path, make_log) -> None:
    from cvatool import io

    path = tmp_path / "x.parquet"
    io.write_log(make_log(rows=400, episodes=1), path)
    code = (
        "import sys\nfrom cvatool.cli import main\n"
        f"sys.argv = ['cvatool', 'identify', {str(path)!r}, '--procedure', 'aic', '--json']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass"
    )
    loaded = _loaded(code)
    assert "cvatool" in loaded and "pyarrow" in loaded and "numpy" in loaded
    assert not loaded & {"pandas", "scipy", "matplotlib", "mcap"}


def test_version_comes_from_the_package_metadata() -> None:
    from importlib.metadata import version

    from typer.testing import CliRunner

    import cvatool
    from cvatool.cli import app

    res = CliRunner().invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout == f"cvatool {version('cvatool')}\n"
    assert cvatool.__version__ == version("cvatool")
    assert CliRunner().invoke(app, ["-V"]).stdout == res.stdout
