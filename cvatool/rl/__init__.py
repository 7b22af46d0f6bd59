"""Q-learning on the quantized CVA state (paper: "Reinforcement Learning", Eq. 9, Table 4).

Public API::

    quantize(x, edges) / PAPER_BINS / LOST      the paper's 5 cells at -2, -1, 1, 2; NaN -> LOST
    CVAEncoder, CurrentEncoder, DiscreteEncoder state kinds cva / current / discrete
    StateStream                                 running windows for batched environments
    load_task_models(folder, task, agents)      the <agent>.json models of a task's agents
    macro_transitions(...) / MacroBatch         held actions as semi-MDP transitions
    QLearner / QTable                           Eq. 9 with the semi-MDP target, alpha = visits^-p
    OnlineQLearning(encoder, ...).fit(env)      batched online learning in VecSoccerEnv
    OfflineQ(...).fit(transitions)              vectorised sweeps to the fixed point
    learn_online / learn_offline / make_encoder what `cvatool learn` calls
    write_qtable / read_qtable                  the Q-table Parquet file and its metadata
    GreedyQPolicy / evaluate_policy / wilson_interval   what `cvatool evaluate` runs
    reproduce_learning                          Table 4 beside the paper's numbers

References: Watkins (1989); Bradtke & Duff (1995); Sutton, Precup & Singh (1999).
"""

from __future__ import annotations

from .estimators import TASK_AGENTS, load_task_models
from .evaluate import Evaluation, GreedyQPolicy, evaluate_policy, wilson_interval
from .macro import MacroBatch, MacroTransitions, macro_transitions
from .offline import OfflineQ
from .online import OnlineQLearning
from .qlearning import QLearner, QTable
from .qtable import read_qtable, write_qtable
from .quantize import LOST, PAPER_BINS, Standardizer, StateIndex, quantize
from .states import CurrentEncoder, CVAEncoder, DiscreteEncoder, StateEncoder, StateStream

__all__ = [
    "LOST",
    "PAPER_BINS",
    "TASK_AGENTS",
    "CVAEncoder",
    "CurrentEncoder",
    "DiscreteEncoder",
    "Evaluation",
    "GreedyQPolicy",
    "MacroBatch",
    "MacroTransitions",
    "OfflineQ",
    "OnlineQLearning",
    "QLearner",
    "QTable",
    "StateEncoder",
    "StateIndex",
    "StateStream",
    "Standardizer",
    "evaluate_policy",
    "load_task_models",
    "macro_transitions",
    "quantize",
    "read_qtable",
    "wilson_interval",
    "write_qtable",
]
