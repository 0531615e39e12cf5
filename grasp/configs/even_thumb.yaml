# The firm grip as it was before the thumb was made stiffer than the fingers: every digit's
# servo at 3 N·m/rad (the default's thumb is at 8). Read over the defaults with `--config`;
# it reproduces the figures the README dates before the stiffer thumb ("How hard it grips").
controller:
  thumb: {kp: 3.0, damping_ratio: 1.0, ki_per_s: 0.0}
