# The softer grip the project shipped before the firm one: finger and thumb servos 1 N·m/rad
# (the default's fingers 3, its thumb 8), critically damped as the default, point contact as
# shipped. The default's fingers press about 2.5 times as hard and hold more through the
# pushes; measured in the README ("Contact models", "How hard it grips"): `grasp train --config
# grasp/configs/soft_grip.yaml`, then `grasp eval --config grasp/configs/soft_grip.yaml
# --policy DIR/policy.npz ...`.
controller:
  finger: {kp: 1.0, damping_ratio: 1.0, ki_per_s: 0.0}
  thumb: {kp: 1.0, damping_ratio: 1.0, ki_per_s: 0.0}
