"""The paper's appendix analyses, one module each, as pure functions a flow fans out over seeds.

Each module has a per-seed function (``*_seed``: fit, measure, return plain rows with stable keys) and
summary functions over the rows of all seeds (tidy rows again): proxy_ablation (the weighted
partition-function proxy against its three alternatives, paired t-tests), scalability (regret as
view-invariant configurations are added), sweeps (one-at-a-time settings), policy (chosen vs truly best
model by category and elevation). The README's routing section maps them to the paper's tables and figures.
"""
