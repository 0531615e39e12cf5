# A firmer grip: finger servos three times as stiff (kp 3 N·m/rad, critically damped as
# before), so that the fingers press harder on what they close on and the grasp holds through
# the pushes; point contact as shipped. Measured in the README ("Contact models", "How hard
# it grips"): `grasp train --config grasp/configs/firm_grip.yaml`, then
# `grasp eval --config grasp/configs/firm_grip.yaml --policy DIR/policy.npz ...`.
controller:
  finger: {kp: 3.0, damping_ratio: 1.0, ki_per_s: 0.0}
