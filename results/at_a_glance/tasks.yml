# The tasks of the README's at-a-glance figure: GSAC's default (Phi_0 + 0.1 Phi_1, every level at the
# task's gamma) against SAC at that gamma and against SAC with a longer horizon where it was run. Remade by
#   sb3-delayed report --at-a-glance results/at_a_glance/tasks.yml
- task: "U-maze, goals keep paying: best-goal share (100k)"
  per_cell: results/mazes_every_step_50k/per_cell_100k.csv
  maze: UMaze
  score: best_share
  gsac: gsac_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g997: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "S-maze, goals keep paying: best-goal share (100k)"
  per_cell: results/mazes_every_step_50k/per_cell_100k.csv
  maze: SMaze
  score: best_share
  gsac: gsac_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g997: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "U-maze, success ends the episode: return (100k)"
  per_cell: results/mazes_once_terminal_100k/per_cell.csv
  maze: UMaze
  gsac: gsac_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g997: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "S-maze, success ends the episode: return (100k)"
  per_cell: results/mazes_once_terminal_100k/per_cell.csv
  maze: SMaze
  gsac: gsac_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g997: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "MountainCarContinuous (50k)"
  results: results/mountaincar
  env: MountainCarContinuous-v0
  budget: 50000
  gsac: gsac
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)"}
- task: "PointMaze_Medium, HER: success on 100 shared goals (100k)"
  episodes: results/pointmaze_medium/reach/reach.csv
  gsac: gsac
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_matched: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "FetchReach-v4, HER: success on 100 shared goals (20k)"
  episodes: results/fetch_reach/goal_success/episodes.csv
  gsac: gsac
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)"}
- task: "Hopper-v5 (100k)"
  results: results/mujoco_default
  env: Hopper-v5
  budget: 100000
  gsac: gsac_d1_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g995: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "Walker2d-v5 (100k)"
  results: results/mujoco_default
  env: Walker2d-v5
  budget: 100000
  gsac: gsac_d1_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g995: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "HalfCheetah-v5 (100k)"
  results: results/mujoco_default
  env: HalfCheetah-v5
  budget: 100000
  gsac: gsac_d1_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g995: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "Ant-v5 (100k)"
  results: results/mujoco_default
  env: Ant-v5
  budget: 100000
  gsac: gsac_d1_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g995: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
- task: "Humanoid-v5 (100k)"
  results: results/mujoco_default
  env: Humanoid-v5
  budget: 100000
  gsac: gsac_d1_w01
  baselines: {sac: "SAC, the gamma of GSAC's levels (0.99; MountainCar 0.9999, FetchReach 0.95)", sac_g995: "SAC, longer gamma (mazes 0.997, PointMaze 0.9947, MuJoCo 0.995)"}
