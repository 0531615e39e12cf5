# The fingertip pinch: the pinch posture's index flexed further (flex1 1.3 rad, flex2 1.2, in
# place of 0.9 and 0.9), so that its tip meets the thumb's (the shipped posture leaves the
# thumb's tip 9 mm from the pinch point and pinches nothing narrower than about 1.8 cm), and the
# pinch point moved to where they meet. Read over the shipped defaults:
#   grasp eval --config grasp/configs/tip_pinch.yaml ...
# It changes training too (exploration tries the pinch on the box): README, "The test set".
controller:
  # Tip to tip the thumb opposes the index alone: at the shipped 8 N·m/rad it pushed a 1.6 cm
  # marker out of the pinch (README, "The test set"), so here it keeps the fingers' gains.
  thumb: {kp: 3.0, damping_ratio: 1.0, ki_per_s: 0.0}
  pinch_point_m: [0.019, -0.0366]
  firm_pinch_width_m: 0.0  # its own pinch on every object, as measured (no pinch_firm)
  rim_pinch_height_m: 0.0  # ... and a ring landed on as any object (the rim pinch's firm joints)
  postures:
    pinch:
      thumb_abd: 0.35
      thumb_flex1: 0.5
      thumb_flex2: 0.5
      thumb_flex3: 0.4
      index_abd: 0.0
      index_flex1: 1.3
      index_flex2: 1.2
      index_flex3: 0.5
      middle_flex1: 1.5
      middle_flex2: 1.6
      middle_flex3: 1.2
      ring_flex1: 1.5
      ring_flex2: 1.6
      ring_flex3: 1.2
      little_flex1: 1.5
      little_flex2: 1.6
      little_flex3: 1.2
learner:
  # The shipped rules, the windows at the pinch point moved with it (the low pinch's depth,
  # controller.low_pinch_depth_m, was measured with the shipped pinch only).
  strategies:
    - {where: "yaw_HO > 0.2 and q_index_2 < 0.2", prefer: turn_ccw, by: 30.0}
    - {where: "yaw_HO < -0.2 and q_index_2 < 0.2", prefer: turn_cw, by: 30.0}
    - {where: "abs(yaw_HO) <= 0.2 and q_index_2 < 0.2", prefer: approach, by: 20.0}
    - {where: "abs(yaw_HO) <= 0.2 and gap_PO_z < 0.02 and abs(v_PO_z) < 0.01 and p_PO_x > 0.04 and p_PO_x < 0.07 and abs(p_PO_y) < 0.01 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: close, by: 40.0}
    - {where: "q_index_2 >= 0.2", prefer: close, by: 60.0}
    - {where: "abs(yaw_HO) <= 0.2 and p_PO_z < 0.05 and e_PO_y > 0.045 and abs(v_PO_z) < 0.01 and p_PO_x > 0.05 and p_PO_x < 0.07 and abs(p_PO_y) < 0.01 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and p_PO_z < 0.05 and e_PO_y > 0.045", prefer: pinch, by: 80.0}
    - {where: "gap_PO_z < 0.02 and e_PO_x < 0.018 and e_PO_y < 0.018 and abs(v_PO_z) < 0.01 and p_PO_x > 0.009 and p_PO_x < 0.029 and p_PO_y > -0.047 and p_PO_y < -0.027 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and e_PO_x < 0.018 and e_PO_y < 0.018", prefer: pinch, by: 80.0}
    - {where: "p_PO_z < 0.06 and abs(v_PO_z) < 0.01 and p_PO_x > 0.009 and p_PO_x < 0.029 and p_PO_y > -0.047 and p_PO_y < -0.027 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and p_PO_z < 0.08 and p_PO_x > 0.004 and p_PO_x < 0.034 and p_PO_y > -0.052 and p_PO_y < -0.022", prefer: pinch, by: 80.0}
    # The rim pinch's rules, as shipped (the rim pinch itself is off here).
    - {where: "p_PO_z < gap_PO_z + 0.012 and e_PO_x > 0.03 and e_PO_y > 0.03 and p_PO_z > 0.065 and p_PO_z < 0.076 and abs(v_PO_z) < 0.01 and p_PO_x > -0.035 and p_PO_x < 0.015 and p_PO_y > -0.047 and p_PO_y < -0.027 and abs(v_PO_x) < 0.03 and abs(v_PO_y) < 0.03", prefer: pinch, by: 50.0}
    - {where: "q_index_2 >= 0.2 and p_PO_z > 0.06 and p_PO_z < gap_PO_z + 0.015 and e_PO_x > 0.03 and e_PO_y > 0.03 and e_PO_x < e_PO_y + 0.01 and e_PO_y < e_PO_x + 0.01 and p_PO_x > -0.05 and p_PO_x < 0.04 and p_PO_y > -0.06 and p_PO_y < 0.02", prefer: pinch, by: 80.0}
