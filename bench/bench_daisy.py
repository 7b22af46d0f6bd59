"""Real data: identify the four DaISy sets, fit on the first half, predict the second.

For each set shipped in ``tests/data`` (``tests/data/README.md``: the four
DaISy sets, converted to the log contract) prints the
selected (l, n) and the one-step prediction error on the held-out second half
(RMS error / std of each output, averaged over outputs) for three searches:
``--procedure aic``, the paper's procedure with the threshold off
(``--threshold -inf``: the l-rule alone decides), and the defaults (threshold 0,
which is in pixel units and so stops at once on these outputs), beside the
order the literature reports.

    python -m bench.bench_daisy
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cvatool import io
from cvatool.contract import Log
from cvatool.errors import CvatoolError
from cvatool.ident import Model, SearchOptions, identify_log
from cvatool.ident.predict import prediction_table

LITERATURE = {"dryer": 4, "ballbeam": 2, "cd_player_arm": 8, "glassfurnace": 5}
SEARCHES = {
    "aic": SearchOptions(procedure="aic"),
    "paper, no threshold": SearchOptions(threshold=float("-inf")),
    "default": SearchOptions(),
}


DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
"""The DaISy logs, in the repository."""


def held_out_error(log: Log, options: SearchOptions) -> tuple[int, int, float]:
    """Fit on the first half, return (l, n, mean RMS/std on the second half)."""
    table = log.table
    half = len(table) // 2
    first = Log(table.iloc[:half].reset_index(drop=True), log.metadata, log.source)
    second = Log(table.iloc[half:].reset_index(drop=True), log.metadata, log.source)
    ((agent, ident),) = identify_log(first, options=options).items()
    if isinstance(ident, Exception):
        raise ident
    model = Model.of(ident, log.source)
    pred = prediction_table(model, second)
    ratios = []
    for col in model.outputs:
        err = pred[f"err.{col[2:]}"].to_numpy()
        ok = np.isfinite(err)
        ratios.append(np.sqrt(np.mean(err[ok] ** 2)) / np.std(pred[col].to_numpy()[ok]))
    return ident.l, ident.n, float(np.mean(ratios))


def main() -> None:
    """Print the real-data table (the README's)."""
    base = DATA
    head = "| set | N | m | q | literature n |" + "".join(f" {k} (l, n, err) |" for k in SEARCHES)
    print(head)
    print("|" + "---|" * (5 + len(SEARCHES)))
    for name, lit in LITERATURE.items():
        log = io.read_log(base / f"{name}.parquet")
        (agent,) = log.agents
        cells = []
        for options in SEARCHES.values():
            try:
                l, n, err = held_out_error(log, options)
                cells.append(f"{l}, {n}, {err:.3f}")
            except CvatoolError as e:
                cells.append(f"failed: {e}")
        m, q = len(log.inputs), len(log.outputs(agent))
        print(f"| {name} | {len(log.table)} | {m} | {q} | {lit} | " + " | ".join(cells) + " |")
    print("err = one-step RMS error / std on the second half, mean over outputs")


if __name__ == "__main__":
    main()
