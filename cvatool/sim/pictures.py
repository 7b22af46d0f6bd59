"""Make the README's pictures: one camera view and one top view of a simulated scene.

Usage::

    python -m cvatool.sim.pictures OUTDIR        # what `make docs-images` runs (docs/img)

A staged scene: the learner, a standing opponent and a ball rolled past them
(:data:`LEARNER`, :data:`AGENT`, :data:`BALL`), moved for :data:`STEPS` steps by
the simulator's physics; writes the last step's camera view (``camera.png``, at
the camera's resolution) and top view with the ball's trail (``top.png``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .env import SoccerEnv
from .foxglove import png
from .render import Renderer
from .settings import Settings
from .world import STOP

LEARNER = (-0.6, -0.45, 0.35)
"""The learner's pose (x, y, theta) in the picture..."""
AGENT = (0.75, 0.45, 1.9)
"""... the opponent's (standing still)..."""
BALL = (-0.55, 0.75, 0.55, -0.3)
"""... and the ball's start (x, y, vx, vy), rolled for :data:`STEPS` steps."""
STEPS = 30


def pictures(steps: int = STEPS) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """(camera view, top view) of the staged scene after ``steps`` steps of the physics.

    Raises
    ------
    RuntimeError
        When the scene does not show every object (after a settings change).
    """
    s = Settings().with_overrides({"explore.roll_interval": 0})
    env = SoccerEnv(task="explore", opponent="stationary", settings=s, max_steps=steps + 1)
    env.reset(seed=0)
    w, idx = env.world, np.zeros(1, dtype=np.int64)
    for robot, (x, y, th) in enumerate((LEARNER, AGENT)):
        w.set_robot(idx, robot, np.array([x]), np.array([y]), np.array([th]))
    w.set_ball(idx, *(np.array([v]) for v in BALL))
    trail = [env.snapshot().ball]
    for _ in range(steps):
        obs, _, _, _, _ = env.step(STOP)
        trail.append(env.snapshot().ball)
    if np.isnan(obs).any():
        raise RuntimeError(
            "the staged scene does not show every object: "
            f"{[n for n, v in zip(env.feature_names, obs, strict=True) if v != v]}"
        )
    renderer = Renderer(s)
    snap = env.snapshot()
    return renderer.camera(snap), renderer.top(snap, trail)


def main(argv: Sequence[str] | None = None) -> int:
    """Write ``camera.png`` and ``top.png`` into OUTDIR."""
    parser = argparse.ArgumentParser(
        prog="python -m cvatool.sim.pictures", description=__doc__.splitlines()[0]
    )
    parser.add_argument("outdir", type=Path)
    args = parser.parse_args(argv)
    camera, top = pictures()
    args.outdir.mkdir(parents=True, exist_ok=True)
    for name, img in (("camera.png", camera), ("top.png", top)):
        (args.outdir / name).write_bytes(png(img, level=9))
    print(
        f"{args.outdir}: camera.png {camera.shape[1]}x{camera.shape[0]}, top.png "
        f"{top.shape[1]}x{top.shape[0]}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
