PointMaze_Medium-v3:
  gamma: 0.994737
  learning_starts: 1000
  n_timesteps: 200000.0
  policy: MultiInputPolicy
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: dict(goal_selection_strategy='future', n_sampled_goal=4)
