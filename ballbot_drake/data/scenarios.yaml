# Named closed-loop scenarios for `ballbot-drake simulate --scenario NAME`
# (or a YAML file of the same shape).  Angles in degrees, distances in m,
# times in s.  `plant` scales the simulated robot's Table I parameters
# (the planner and controllers keep the nominal model); `gains` overrides
# ControllerGains fields.
paper_1m:
  target_x: 1.0
  target_y: 0.0
paper_1_1:
  target_x: 1.0
  target_y: 1.0
paper_1_1_no_tracking:
  target_x: 1.0
  target_y: 1.0
  tracking: false
lqr_1_1:
  target_x: 1.0
  target_y: 1.0
  controller: lqr
free_form_1_1:
  target_x: 1.0
  target_y: 1.0
  profile: free
heavy_body_1_1:
  target_x: 1.0
  target_y: 1.0
  plant_scale:
    m_body: 1.2
    I_body: 1.2
slippery_floor_1m:
  target_x: 1.0
  target_y: 0.0
  plant_scale:
    D_c: 0.5
    D_v: 0.5
softer_balancing_1m:
  target_x: 1.0
  target_y: 0.0
  gains:
    balance_kp: 4000.0
    balance_kd: 1500.0
