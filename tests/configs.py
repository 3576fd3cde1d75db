"""Parameter-file texts shared by tests and benchmarks (one copy of each setting)."""

from __future__ import annotations


def molnar_text(T: str = '"5/3"', gamma: str = "5") -> str:
    """Molnar, Orosz & Ames's setting (arXiv 2309.00074): molnar law, no saturation,
    rho = 1 + T v, h_st 5, kappa 0.6, v, v1 in [0, 15] (as examples/molnar_chart.toml)."""
    return f"""name = "molnar"
[limits]
max_decel = inf
max_accel = inf
max_power = inf
[ccc]
variant = "molnar"
h_st = 5
kappa = 0.6
v_max = 15
alpha = 0.6
beta = 0.6
[rho]
model = "time-headway"
d0 = 1
T = {T}
[domain]
v = [0, 15]
v1 = [0, 15]
a1 = [-3, 2]
[cbf]
gamma = {gamma}
"""
