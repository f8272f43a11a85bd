"""secmarl: security-aware multi-agent planning under LTL tasks.

Implements Mitsos, Dimarogonas and Liu, *Security-Aware Planning and Control of Multi-Agent
Systems with LTL Tasks*: polytope abstractions with QP-checked (CBF) transitions, the Type-A/B
secure constructions (Twin-gWTS, Secure Twin-gWTS, Type-B gWTS), the product with a Büchi
automaton, optimal prefix-suffix plans, and their continuous trajectories.
"""

__version__ = "0.1.0"
