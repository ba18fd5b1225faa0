"""The paper's tabular experiments, one runnable module each.

Every module runs as ``python -m sb3_delayed.experiments.<name>`` with flags for a reduced grid and
``--out`` (default ``results/tabular/``); it writes a CSV, a PNG and ``<name>_command.txt`` (the exact
command and its wall time) and prints its wall time.

- ``phi_coefficients``: the normalised weights Phi_D(t), D = 0..9 (paper Figure 2).
- ``value_maps``: U-maze optimal values and greedy arrows, geometric against delayed (Figure 1 b, c).
- ``stationary``: delayed policy iteration as D grows, random against gamma_0-optimal start.
- ``h_close``: H-close optimal control as the horizon H grows, both tails.
- ``blackwell``: the corridor study, success of delayed policy iteration over (D, gamma).
"""
