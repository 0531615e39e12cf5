# The four fingers' servos push with at most 0.75 N·m (half the hand model's 1.5 N·m); the
# thumb keeps its own. Read over the defaults with `--config`. A closed grip presses at these
# limits, so the fingers squeeze half as hard and the thumb, braced against them, with them:
# point contact sinks less deep, and some grasps hold less (README, "How deep it sinks").
controller:
  finger: {kp: 3.0, damping_ratio: 1.0, ki_per_s: 0.0, effort_limit: 0.75}
