"""The paper's experiments: the tabular ones, one runnable module each, and the maze study's analysis.

Every module runs as ``python -m sb3_delayed.experiments.<name>`` with flags for a reduced grid and
``--out`` (default ``results/tabular/``); it writes a CSV, a PNG and ``<name>_command.txt`` (the exact
command and its wall time) and prints its wall time.

- ``phi_coefficients``: the normalised weights Phi_D(t), D = 0..9 (paper Figure 2).
- ``value_maps``: U-maze optimal values and greedy arrows, geometric against delayed (Figure 1 b, c).
- ``stationary``: delayed policy iteration as D grows, random against gamma_0-optimal start.
- ``h_close``: H-close optimal control as the horizon H grows, both tails.
- ``blackwell``: the corridor study, success of delayed policy iteration over (D, gamma).

The continuous deceptive mazes' study (trained by ``benchmarks/mazes.py``) has its two analysis stages
here, as functions (not runnable modules):

- ``maze_geometry``: the scripted controller's arrival times at both goals from every cell, the goal each
  criterion prefers at them, and the contested cells read back from ``geometry.csv``.
- ``maze_summary``: the tables and figures of the per-cell evaluations of one budget.

``pointmaze_reach`` (runnable, ``--results <comparison folder>``) measures a comparison's agents on
gymnasium-robotics' PointMaze: success on shared starts and goals against their maze distance.
"""
