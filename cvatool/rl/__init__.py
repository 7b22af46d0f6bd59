"""Q-learning on the quantized CVA state (paper: "Reinforcement Learning", Eq. 9, Table 4).

Public API::

    LearnConfig / LearnConfig.paper()           every setting; default = the tuned configuration
    quantize(x, edges) / PAPER_BINS / LOST      the paper's 5 cells at -2, -1, 1, 2; NaN -> LOST
    CVAEncoder, CurrentEncoder, DiscreteEncoder state kinds cva / current / discrete
    StateStream                                 running windows for batched environments
    load_task_models(folder, task, agents)      the <agent>.json models of a task's agents
    macro_transitions(...) / MacroBatch         held actions as semi-MDP transitions
    QLearner / QTable                           Eq. 9 with the semi-MDP target, alpha = visits^-p
    OnlineQLearning(encoder, ...).fit(env)      batched online learning in VecSoccerEnv
    OfflineQ(...).fit(transitions)              vectorised sweeps to the fixed point
    make_encoder / learn_online / learn_offline what `cvatool learn` calls, with a LearnConfig
    write_qtable / read_qtable                  the Q-table Parquet file and its metadata
    GreedyQPolicy / evaluate_policy / wilson_interval   what `cvatool evaluate` runs
    greedy_policy_factory(path)                 a Q-table's greedy policy for the simulator

The names are imported on first use.  Table 4's reproduction is
:mod:`cvatool.reproduce.learning`.

References: Watkins (1989); Bradtke & Duff (1995); Sutton, Precup & Singh (1999).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .config import PAPER_BINS, LearnConfig
    from .evaluate import Evaluation, evaluate_named_policy, evaluate_policy, wilson_interval
    from .learn import LearnResult, learn_online, make_encoder
    from .macro import MacroBatch, MacroTransitions, macro_transitions
    from .offline import OfflineQ
    from .offline_logs import learn_offline
    from .online import OnlineQLearning
    from .policy import GreedyPolicyFactory, GreedyQPolicy, greedy_policy_factory
    from .qlearning import QLearner, QTable
    from .qtable import read_qtable, write_qtable
    from .quantize import LOST, Standardizer, StateIndex, quantize
    from .states import CurrentEncoder, CVAEncoder, DiscreteEncoder, StateEncoder
    from .stream import StateStream
    from .task_models import TASK_AGENTS, load_task_models

_MODULES = {
    "LearnConfig": ".config",
    "PAPER_BINS": ".config",
    "TASK_AGENTS": ".task_models",
    "load_task_models": ".task_models",
    "Evaluation": ".evaluate",
    "GreedyQPolicy": ".policy",
    "evaluate_named_policy": ".evaluate",
    "evaluate_policy": ".evaluate",
    "GreedyPolicyFactory": ".policy",
    "greedy_policy_factory": ".policy",
    "wilson_interval": ".evaluate",
    "LearnResult": ".learn",
    "learn_offline": ".offline_logs",
    "learn_online": ".learn",
    "make_encoder": ".learn",
    "MacroBatch": ".macro",
    "MacroTransitions": ".macro",
    "macro_transitions": ".macro",
    "OfflineQ": ".offline",
    "OnlineQLearning": ".online",
    "QLearner": ".qlearning",
    "QTable": ".qlearning",
    "read_qtable": ".qtable",
    "write_qtable": ".qtable",
    "LOST": ".quantize",
    "Standardizer": ".quantize",
    "StateIndex": ".quantize",
    "quantize": ".quantize",
    "CVAEncoder": ".states",
    "CurrentEncoder": ".states",
    "DiscreteEncoder": ".states",
    "StateEncoder": ".states",
    "StateStream": ".stream",
}

__all__ = [
    "CVAEncoder",
    "CurrentEncoder",
    "DiscreteEncoder",
    "Evaluation",
    "GreedyPolicyFactory",
    "GreedyQPolicy",
    "LOST",
    "LearnConfig",
    "LearnResult",
    "MacroBatch",
    "MacroTransitions",
    "OfflineQ",
    "OnlineQLearning",
    "PAPER_BINS",
    "QLearner",
    "QTable",
    "Standardizer",
    "StateEncoder",
    "StateIndex",
    "StateStream",
    "TASK_AGENTS",
    "evaluate_named_policy",
    "evaluate_policy",
    "greedy_policy_factory",
    "learn_offline",
    "learn_online",
    "load_task_models",
    "macro_transitions",
    "make_encoder",
    "quantize",
    "read_qtable",
    "wilson_interval",
    "write_qtable",
]

__getattr__, __dir__ = lazy_exports(__name__, _MODULES)
