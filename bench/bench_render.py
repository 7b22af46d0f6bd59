"""Rendering speed (issue 13): frames/s at the camera's resolution, and the cost of not rendering.

Run: ``python bench/bench_render.py`` (or ``python -m bench``).  Targets: with
rendering, at least 1 000 frames/s at the camera's resolution (256 x 240), the
simulation step included; without it, the simulator slows by at most 10 %
against the step without the rendering hooks (the pre-issue-13 body of
``GymSoccerEnv.step``, timed on the same instance in the same run).  Episodes:
``explore`` with a ``random`` opponent (both robots move, the opponent is often
in view) and random learner actions.  Each figure is the best of interleaved
repetitions; the whole-process figure runs a fresh interpreter (start-up,
imports and renderer set-up included).
"""

from __future__ import annotations

import io
import resource
import subprocess
import sys
import time
import types
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cvatool.sim.foxglove import png
from cvatool.sim.gym import GymSoccerEnv
from cvatool.sim.render import Renderer, Snapshot

CLOCK = time.process_time
"""In-process figures are per CPU second of this process: the machine is shared, and
waiting for a core is not the code's cost (the whole-process figure gives both)."""
FRAMES = 5000
"""Frames per repetition: a trajectory long enough to meet every kind of scene."""


def _actions(n: int) -> list[int]:
    return np.random.default_rng(1).integers(0, 7, n).tolist()


def _env(mode: str | None) -> GymSoccerEnv:
    env = GymSoccerEnv(task="explore", opponent="random", render_mode=mode, max_steps=10**9)
    env.reset(seed=0)
    return env


def _best(runs: dict[str, Callable[[], float]], repeats: int = 5) -> dict[str, float]:
    """Best rate of each run, the runs interleaved so that machine load hits all alike."""
    best = dict.fromkeys(runs, 0.0)
    for _ in range(repeats):
        for name, run in runs.items():
            best[name] = max(best[name], run())
    return best


def _step_before_rendering(
    self: GymSoccerEnv, action: Any
) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
    """``GymSoccerEnv.step`` as it was before issue 13 (no trail bookkeeping)."""
    obs, reward, terminated, truncated, info = self.env.step(int(action))
    return self._fill(obs), reward, terminated, truncated, info


def measure(frames: int = FRAMES) -> dict[str, float]:
    """Frames (or steps) per second of each configuration."""
    acts = _actions(frames)
    plain, rgb, top = _env(None), _env("rgb_array"), _env("top")
    snaps: list[Snapshot] = []
    for a in acts:
        rgb.step(a)
        snaps.append(rgb.env.snapshot())
    renderer = Renderer(rgb.env.settings)
    out = np.empty((renderer.height, renderer.width, 3), dtype=np.uint8)
    image = renderer.camera(snaps[-1])

    def timed(body: Callable[[], None], env: GymSoccerEnv | None = None) -> Callable[[], float]:
        def run() -> float:
            if env is not None:  # every repetition replays the same trajectory
                env.reset(seed=0)
            t0 = CLOCK()
            body()
            return frames / (CLOCK() - t0)

        return run

    old_step = types.MethodType(_step_before_rendering, plain)

    def before() -> None:
        for a in acts:
            old_step(a)

    def after() -> None:
        for a in acts:
            plain.step(a)

    def with_camera() -> None:
        for a in acts:
            rgb.step(a)
            rgb.render()

    def with_top() -> None:
        for a in acts:
            top.step(a)
            top.render()

    def camera_only() -> None:
        for s in snaps:
            renderer.camera(s, out)

    def top_only() -> None:
        for s in snaps:
            renderer.top(s)

    def png_only() -> None:
        for _ in range(frames // 5):
            png(image)

    # the two no-render loops take ~50 ms each: many interleaved repeats beat the load
    # the two no-render loops are short: many interleaved repeats beat the machine's load
    rates = _best({"before": timed(before, plain), "after": timed(after, plain)}, repeats=15)
    rates.update(
        _best(
            {
                "sim+camera": timed(with_camera, rgb),
                "camera": timed(camera_only),
                "sim+top": timed(with_top, top),
                "top": timed(top_only),
            },
            repeats=3,
        )
    )
    rates["png"] = _best({"png": timed(png_only)}, repeats=3)["png"] / 5
    return rates


def encoder_costs(steps: int = 20_000) -> dict[str, float]:
    """Seconds per row: simulating a log, writing it as MCAP plain, with Foxglove topics, rendered.

    ``sim -o log.mcap --no-foxglove`` is ``sim`` + ``write``; the default adds the
    Foxglove topics to the write (``foxglove``), ``--render`` also the PNG camera
    view (``render``), both through :func:`cvatool.sim.foxglove_mcap.foxglove_channels`
    (``bench/bench_foxglove.py`` measures the default as whole processes).
    """
    from cvatool.io import mcap as mcap_io
    from cvatool.sim import run
    from cvatool.sim.foxglove_mcap import foxglove_channels

    t0 = CLOCK()
    log = run("explore", "random", episodes=4, steps=steps // 4, seed=0)
    out = {"sim": CLOCK() - t0}
    for name, extra in (("write", None), ("foxglove", ()), ("render", ("camera",))):
        t0 = CLOCK()
        channels = [] if extra is None else foxglove_channels(log, render=extra)
        mcap_io.write(log, io.BytesIO(), extra_channels=channels)
        out[name] = CLOCK() - t0
    n = len(log.table)
    return {k: v / n for k, v in out.items()}


def whole_process(frames: int) -> tuple[float, float]:
    """Wall and CPU seconds of a fresh interpreter that steps and renders ``frames`` frames."""
    code = (
        "import numpy as np\n"
        "from cvatool.sim.gym import GymSoccerEnv\n"
        "env = GymSoccerEnv(task='explore', opponent='random', render_mode='rgb_array',"
        " max_steps=10**9)\n"
        "env.reset(seed=0)\n"
        f"for a in np.random.default_rng(1).integers(0, 7, {frames}).tolist():\n"
        "    env.step(a)\n"
        "    env.render()\n"
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    """Print the figures and the two ratios the issue sets targets on."""
    r = measure()
    print("in-process figures per CPU second (time.process_time)")
    print(
        f"render camera view 256x240, sim step included: {r['sim+camera']:,.0f} frames/s "
        f"(target 1,000); renderer alone {r['camera']:,.0f} frames/s"
    )
    print(
        f"render top view 440x300, sim step included: {r['sim+top']:,.0f} frames/s; "
        f"renderer alone {r['top']:,.0f} frames/s"
    )
    print(f"PNG encoding of a camera frame: {r['png']:,.0f} frames/s")
    slow = r["before"] / r["after"] - 1
    print(
        f"gym step without rendering: {r['after']:,.0f} steps/s, before the rendering hooks "
        f"{r['before']:,.0f} steps/s: {100 * slow:+.1f} % time (target <= +10 %)"
    )
    c = encoder_costs()
    us = {k: 1e6 * v for k, v in c.items()}
    plain = c["sim"] + c["write"]
    print(
        f"sim -o log.mcap --no-foxglove, 20,000-row explore log: simulating {us['sim']:.1f} "
        f"us/row, writing {us['write']:.1f} us/row"
    )
    print(
        f"  with the Foxglove topics (the default): writing {us['foxglove']:.1f} us/row, "
        f"{(c['sim'] + c['foxglove']) / plain:.2f} x --no-foxglove"
    )
    print(
        f"  --render: writing {us['render']:.1f} us/row = {1 / (c['sim'] + c['render']):,.0f} "
        f"frames/s whole run (target 1,000), {(c['sim'] + c['render']) / plain:.2f} x plain"
    )
    n = 10_000
    start = min(whole_process(0) for _ in range(2))
    total = whole_process(n)
    for k, what in enumerate(("wall", "CPU")):
        print(
            f"whole process, sim step + camera view, {n:,} frames, {what} time: "
            f"{total[k]:.2f} s = {n / total[k]:,.0f} frames/s with start-up "
            f"({start[k]:.2f} s), {n / (total[k] - start[k]):,.0f} frames/s without"
        )


if __name__ == "__main__":
    main()
