# The paper's learner (SPEC 7): one-step SARSA from the six initiation states after value
# iteration of depth 2, the nearest stored state alone, the paper's reward weights and state
# scales, at the plant's time step. `grasp train --config grasp/configs/paper.yaml` (or
# `grasp demo --config ...`) measures the paper's form beside the shipped defaults.
reward:
  wp: 0.1
scene:
  elongated_ratio: 0.0  # every object's turn read in its own frame
  symmetric_half_turn: false  # ... over the whole circle
learner:
  episodes: 300
  episodes_per_round: 8
  value_iteration_depth: 2
  start_draws: false
  replay_backward: false
  trace_decay: 0.0
  grasp_test: none
  time_step_s: 0.0
  exploration_hold: 1.0
  neighbours: 1
  kernel_width: 1.0
  kernel_read: values
  discount: 0.9
  scale_angle_rad: 0.3
  scale_joint_rad: 0.2
demo:
  # The learner alone decides every decision_period_s (0.1 s), trains learner.episodes and
  # approaches at controller.approach_speed_m_per_s.
  alone_decision_period_s: 0.0
  alone_episodes: 0
  alone_approach_speed_m_per_s: 0.0
