"""npm packages for tests: installed once into pytest's cache, or the test is skipped.

Without node or npm, or without a reachable registry, the calling test skips
within seconds and says why.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from cvatool.sim import foxglove as fx


def npm_folder(
    config: pytest.Config,
    tmp_factory: pytest.TempPathFactory,
    name: str,
    packages: list[str],
    probe: str,
) -> Path:
    """A folder whose ``node_modules`` holds ``packages`` (``probe`` = a path inside it)."""
    npm, node = shutil.which("npm"), shutil.which("node")
    if npm is None or node is None:
        pytest.skip("npm or node is not installed")
    try:
        folder = Path(config.cache.mkdir(name))  # type: ignore[union-attr]
    except AttributeError:  # the cache plugin is disabled
        folder = tmp_factory.mktemp("npm")
    if not (folder / "node_modules" / probe).exists():
        try:
            # few, short retries: without a registry the test skips within seconds
            subprocess.run(
                [
                    npm,
                    "install",
                    "--prefix",
                    str(folder),
                    "--no-audit",
                    "--no-fund",
                    "--no-save",
                    "--prefer-offline",
                    "--fetch-retries=1",
                    "--fetch-retry-mintimeout=1000",
                    "--fetch-retry-maxtimeout=3000",
                    "--fetch-timeout=30000",
                    "--loglevel=error",
                    *packages,
                ],
                check=True,
                capture_output=True,
                timeout=300,
            )
        except (subprocess.SubprocessError, OSError) as err:
            pytest.skip(f"npm could not install {' '.join(packages)} (no registry?): {err}")
    return folder


def foxglove_schemas(
    config: pytest.Config, tmp_factory: pytest.TempPathFactory
) -> dict[str, dict[str, Any]]:
    """The JSON Schemas of ``@foxglove/schemas`` (:data:`fx.SCHEMAS_VERSION`), by schema name."""
    folder = npm_folder(
        config,
        tmp_factory,
        f"npm-foxglove-schemas-{fx.SCHEMAS_VERSION}",
        [f"@foxglove/schemas@{fx.SCHEMAS_VERSION}"],
        "@foxglove/schemas/package.json",
    )
    package = folder / "node_modules" / "@foxglove" / "schemas"
    script = (
        "const s = require(process.argv[1]); const o = {};"
        "for (const k of Object.keys(s)) if (s[k] && s[k].title) o[s[k].title] = s[k];"
        "process.stdout.write(JSON.stringify(o));"
    )
    done = subprocess.run(
        ["node", "-e", script, str(package / "jsonschema")],
        check=True,
        capture_output=True,
        timeout=60,
    )
    schemas: dict[str, dict[str, Any]] = json.loads(done.stdout)
    return schemas
