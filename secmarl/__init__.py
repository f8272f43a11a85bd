"""secmarl: security-aware multi-agent planning under LTL tasks.

Implements Mitsos, Dimarogonas and Liu, *Security-Aware Planning and Control of Multi-Agent
Systems with LTL Tasks*: polytope abstractions with QP-checked (CBF) transitions, the Type-A/B
secure constructions (Twin-gWTS, Secure Twin-gWTS, Type-B gWTS), the product with a Büchi
automaton, optimal prefix-suffix plans, and their continuous trajectories.

The sub-packages follow the paper's pipeline, each depending only on those before it
(``docs/architecture.md``)::

    geometry      polytopes and partitions of the workspace          Sec. 2.1, 2.3
    ltl           formulas, LTL -> Büchi, lasso semantics, labels    Sec. 2.5
    scenario      the TOML model: regions, agents, task, control     Sec. 2.2, 5
    abstraction   CBF-QP feasibility, one WTS per agent, the gWTS    Sec. 4.2, Defs. 1-2
    security      Type-B gWTS, Twin / Secure Twin-gWTS, credible     Defs. 5-10
                  copies, crossing orders
    plan          plan(), evaluate(), diagnosis; Algorithm 1, the    Sec. 4.3-4.4, Alg. 1
                  A* product search, its bounds and kernels
    trajectory    the continuous trajectory of a plan                Alg. 1, line 11
    verify        logged rollouts: LTL acceptance, Type-A/B          Defs. 5-7
    plots         one palette, one module per figure                 Fig. 2
    envs, rl, cli the PettingZoo environment, RL comparisons, the command line

``secmarl.util`` holds what every stage uses (atomic file output, work budgets) and
``secmarl.errors`` the exception tree.
"""

from secmarl import _moved

__version__ = "0.1.0"

_moved.install()
