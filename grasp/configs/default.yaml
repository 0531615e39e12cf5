# The committed defaults of the grasping diagram (see grasp/config.py for each field).
# Angles in radians, lengths in metres, times in seconds.
plant:
  time_step: 0.001
  contact_model: point
  discrete_contact_approximation: lagged
controller:
  control_period_s: 0.02
  palm: {kp: 3000.0, damping_ratio: 1.0, ki_per_s: 4.0}
  wrist: {kp: 20.0, damping_ratio: 1.0, ki_per_s: 0.0}
  finger: {kp: 3.0, damping_ratio: 1.0, ki_per_s: 0.0}  # the firm grip (README, "How hard it grips")
  thumb: {kp: 8.0, damping_ratio: 1.0, ki_per_s: 0.0}  # it opposes the four fingers
  palm_speed_m_per_s: 0.12
  wrist_speed_rad_per_s: 1.5
  finger_speed_rad_per_s: 3.0
  thumb_speed_rad_per_s: 6.0
  approach_clearance_m: 0.004
  approach_align_tolerance_m: 0.01
  approach_safe_height_m: 0.03
  turn_clearance_m: 0.045  # a turn beside an object climbs that far above its top (README)
  approach_speed_m_per_s: 0.12  # the learner alone's: demo.alone_approach_speed_m_per_s
  narrow_reach_m: 0.018  # narrower than this along both palm axes: under the pinch point
  low_pinch_depth_m: 0.05  # a rod lying across the fingers: under it too, the palm this far above
  wide_close_width_m: 0.075  # this wide across its footprint's least width: closed on with close_wide
  wide_press_m: 0.011  # ... and landed on 1.1 cm lower, the palm pressed on its top (README)
  tall_height_m: 0.125  # this tall at rest: brought under tall_grasp_centre_m (README)
  tall_grasp_centre_m: [0.05, 0.0]  # 1 cm nearer the thumb than grasp_centre_m
  tall_finger_speed_rad_per_s: 1.5  # ... and closed on with the fingers at half speed (README)
  firm_pinch_width_m: 0.045  # no wider than this at rest (a pen standing): pinched with pinch_firm
  rim_pinch_height_m: 0.058  # a flat ring: its rim under the pinch point, the palm this far above it
  pinch_point_m: [0.0355, -0.037]  # where thumb and index meet in the pinch posture (x, y in P)
  grasp_centre_m: [0.06, 0.0]  # where the approach brings the object (x, y in P), under the fingers
  # Finger postures that the finger actions drive toward. A posture names only the joints it
  # moves; the others keep their targets.
  postures:
    open:
      thumb_abd: 1.00
      thumb_flex1: -1.00
      thumb_flex2: 0.10
      thumb_flex3: 0.10
      index_abd: -0.08
      middle_abd: -0.02
      ring_abd: 0.03
      little_abd: 0.10
      index_flex1: 0.0
      index_flex2: 0.10
      index_flex3: 0.05
      middle_flex1: 0.0
      middle_flex2: 0.10
      middle_flex3: 0.05
      ring_flex1: 0.0
      ring_flex2: 0.10
      ring_flex3: 0.05
      little_flex1: 0.0
      little_flex2: 0.10
      little_flex3: 0.05
    close:
      thumb_abd: 0.20
      thumb_flex1: 0.60
      thumb_flex2: 1.00
      thumb_flex3: 0.80
      index_flex1: 1.20
      index_flex2: 1.40
      index_flex3: 1.00
      middle_flex1: 1.20
      middle_flex2: 1.40
      middle_flex3: 1.00
      ring_flex1: 1.20
      ring_flex2: 1.40
      ring_flex3: 1.00
      little_flex1: 1.20
      little_flex2: 1.40
      little_flex3: 1.00
    close_wide:  # the thumb of `close` on a wide object (controller.wide_close_width_m)
      thumb_abd: 0.20
      thumb_flex1: 0.80
      thumb_flex2: 0.30
      thumb_flex3: 0.20
    pinch_firm:  # the joints of `pinch` on a thin upright (controller.firm_pinch_width_m)
      thumb_flex1: 0.70
      index_flex1: 1.10
      index_flex2: 1.00
    adduct:
      thumb_abd: 0.0
      index_abd: 0.0
      middle_abd: 0.0
      ring_abd: 0.0
      little_abd: 0.0
    abduct:
      thumb_abd: 1.50
      index_abd: -0.30
      middle_abd: -0.10
      ring_abd: 0.10
      little_abd: 0.30
    pinch:
      thumb_abd: 0.35
      thumb_flex1: 0.50
      thumb_flex2: 0.50
      thumb_flex3: 0.40
      index_abd: 0.0
      index_flex1: 0.90
      index_flex2: 0.90
      index_flex3: 0.50
      middle_flex1: 1.50
      middle_flex2: 1.60
      middle_flex3: 1.20
      ring_flex1: 1.50
      ring_flex2: 1.60
      ring_flex3: 1.20
      little_flex1: 1.50
      little_flex2: 1.60
      little_flex3: 1.20
reward:
  # The paper's weights (R = wp·Rp + wc·Rc + wq·Rq − wv·Rv − we·Re) but for wp, 0.1 in the
  # paper: drawing the palm to the object 100 times harder is what lets a learner with no rules
  # find the object from drawn starts (grasp/configs/paper.yaml has the paper's form).
  wp: 10.0
  wc: 0.5
  wq: 1000.0
  wv: 0.2
  we: 0.001
  transient_speed_m_per_s: 0.005
  friction_pyramid_edges: 8
decision_period_s: 0.1
scene:
  object: box
  object_xy_m: [0.0, 0.0]
  object_yaw_rad: 0.0
  palm_start_from_top_m: [0.0, 0.0, 0.1]  # from the centre of the object's top
  wrist_start_rad: 0.0
  start_posture: open
  hand_gravity: false
  elongated_ratio: 2.0  # a footprint twice as long as wide: its turn read from its long axis
  elongated_half_turn: true  # ... modulo a half turn if it has no head or tail (a rod): ±π/2
  symmetric_half_turn: true  # ... and any footprint the same turned a half turn (box, can): ±π/2
  symmetric_quarter_turn: false  # ... and a quarter turn (box, can), ±π/4: off (README)
  reach_depth_m: 0.03  # e_PO_x, e_PO_y read what lies within this of its top (a neck, a tip)
learner:
  # Strategies (SPEC 8), judged at the state the policy is in: turn the wrist until the object
  # lies across the fingers (yaw_HO within ±0.2 rad; one decision turns 0.15 rad), approach it,
  # close once the palm has come to rest on it with the grasp centre over it (gap_PO_z, the
  # palm's height above the object's top, under 2 cm: the approach lands at 1.65 cm; read as
  # p_PO_z < 0.07 it held on the box, never on an 11 cm can; p_PO_x from 4 to 7 cm: either
  # grasp centre, 6 cm or a tall object's 5, within the approach's 1 cm), and keep closing;
  # a thin object (the palm at rest less than 5 cm above its centre of mass) reaching across
  # the fingers beyond the palm's half-width (e_PO_y > 4.5 cm) is pinched between thumb and
  # index instead of wrapped (the banana: lift 70% wrapped, 100% pinched, shake 35% and 50%;
  # rules alone, 20 trials, seed 1); a small compact one is wrapped (a pinch squeezed the 5 cm
  # ball out toward the heel of the hand).
  # Training learns its own values beside the rules' amounts (they never leak into targets).
  # Amounts of 20-60 leave it room to reorder actions where its evidence is strong, but not to
  # erase a strategy the box never needs: with 2-6, training on the box unlearned the turn and
  # the frozen policy lifted the banana in 0 of 20 trials (20-60: 14; 200-600, where the rules
  # alone decide: 14). Figures: README, "Learning".
  strategies:
    - {where: "yaw_HO > 0.2 and q_index_2 < 0.2", prefer: turn_ccw, by: 30.0}
    - {where: "yaw_HO < -0.2 and q_index_2 < 0.2", prefer: turn_cw, by: 30.0}
    - {where: "abs(yaw_HO) <= 0.2 and q_index_2 < 0.2", prefer: approach, by: 20.0}
    - {where: "abs(yaw_HO) <= 0.2 and gap_PO_z < 0.02 and abs(v_PO_z) < 0.01 and p_PO_x > 0.04 and p_PO_x < 0.07 and abs(p_PO_y) < 0.01 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: close, by: 40.0}
    - {where: "q_index_2 >= 0.2", prefer: close, by: 60.0}
    - {where: "abs(yaw_HO) <= 0.2 and p_PO_z < 0.05 and e_PO_y > 0.045 and abs(v_PO_z) < 0.01 and p_PO_x > 0.05 and p_PO_x < 0.07 and abs(p_PO_y) < 0.01 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and p_PO_z < 0.05 and e_PO_y > 0.045", prefer: pinch, by: 80.0}
    # A narrow upright (e_PO_x, e_PO_y under controller.narrow_reach_m: the 2.4 cm thin
    # cylinder) is brought under the pinch point and pinched there, whatever its height.
    - {where: "gap_PO_z < 0.02 and e_PO_x < 0.018 and e_PO_y < 0.018 and abs(v_PO_z) < 0.01 and p_PO_x > 0.025 and p_PO_x < 0.045 and p_PO_y > -0.047 and p_PO_y < -0.027 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and e_PO_x < 0.018 and e_PO_y < 0.018", prefer: pinch, by: 80.0}
    # A thin object lying across the fingers (a rod) is brought under the pinch point too, the
    # palm held up 5 cm above its centre of mass (controller.low_pinch_depth_m), and pinched.
    - {where: "p_PO_z < 0.06 and abs(v_PO_z) < 0.01 and p_PO_x > 0.025 and p_PO_x < 0.045 and p_PO_y > -0.047 and p_PO_y < -0.027 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and p_PO_z < 0.08 and p_PO_x > 0.020 and p_PO_x < 0.050 and p_PO_y > -0.052 and p_PO_y < -0.022", prefer: pinch, by: 80.0}
    # A flat ring (its top within 1.2 cm of its centre of mass, reaching 3 cm or more both
    # ways) whose rim the approach has brought under the pinch point, its centre toward the
    # wrist and the palm 5.8 cm above it (controller.rim_pinch_height_m), is pinched by its rim.
    - {where: "p_PO_z < gap_PO_z + 0.012 and e_PO_x > 0.03 and e_PO_y > 0.03 and p_PO_z > 0.065 and p_PO_z < 0.076 and abs(v_PO_z) < 0.01 and p_PO_x > -0.035 and p_PO_x < 0.015 and p_PO_y > -0.047 and p_PO_y < -0.027 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    # Pinching, it keeps on while the ring, round, thin and still hanging 6 cm or more under
    # the palm's centre (no other grasp holds a thin object so far down), is pushed along the
    # palm (its centre moved 5 cm in 0.2 s).
    - {where: "q_index_2 >= 0.2 and p_PO_z > 0.06 and p_PO_z < gap_PO_z + 0.015 and e_PO_x > 0.03 and e_PO_y > 0.03 and e_PO_x < e_PO_y + 0.01 and e_PO_y < e_PO_x + 0.01 and p_PO_x > -0.05 and p_PO_x < 0.04 and p_PO_y > -0.06 and p_PO_y < 0.02", prefer: pinch, by: 80.0}
  # Departures from the paper's learner, each an option (grasp/configs/paper.yaml turns them
  # all off), chosen by measurement: README, "What learning buys".
  episodes: 300
  episodes_per_round: 8
  value_iteration_depth: 1
  start_draws: true        # episodes start from draws of the evaluation's ranges, any yaw
  moving_share: 0.0        # none of them sliding (0.5: every second; README, "What learning buys")
  replay_backward: true    # λ-returns, replayed from the episode's end
  trace_decay: 0.8
  grasp_test: lift         # Rq only for a grasp that holds through a short lift
  time_step_s: 0.002       # training simulates at 2 ms (evaluation at plant.time_step)
  exploration_hold: 4.0    # an exploratory action is held for 4 decisions on average
  neighbours: 16           # values read from the 16 nearest stored states, kernel-weighted
  kernel_width: 1.5
  kernel_read: advantages  # actions compared where they were tried together
  discount: 0.98
  scale_angle_rad: 3.0     # a turn of the object matters less than a centimetre of the palm
  scale_joint_rad: 0.5
  checkpoint_every: 60
  validation_trials: 10    # the frozen policy on 10 validation draws at every checkpoint
