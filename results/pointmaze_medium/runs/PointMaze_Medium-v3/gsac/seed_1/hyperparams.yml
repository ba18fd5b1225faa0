PointMaze_Medium-v3:
  delay: 1
  gammas:
  - 0.99
  - 0.99
  learning_starts: 1000
  n_timesteps: 200000.0
  policy: MultiInputPolicy
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: dict(goal_selection_strategy='future', n_sampled_goal=4)
