# Named closed-loop scenarios for `ballbot-drake simulate --scenario NAME`
# (or a YAML file of the same shape; `ballbot-drake scenarios` lists them).
# Each is a Scenario (ballbot_drake.simulation.Scenario): a key left out
# keeps its default, and an explicit command-line flag overrides the file.
#   target_x_m, target_y_m: the goal, m (default 1.0, 0.0: the paper's 1 m
#     move)
#   controller: pid | lqr;  tracking: true | false (false: balancing only,
#     the body follows the planned lean open loop);  feedforward: bool
#   profile: sech (Eq. 9) | free;  max_lean_deg: the plan's lean limit, deg
#     (default 0.41);  settle_s: s simulated after the plan (default 8)
#   torque_limit_Nm: motor saturation, N m (default 25; null: unlimited)
#   plant_scale: {BallbotParameters field: factor} on the simulated robot
#     only (the planner and controllers keep the nominal model)
#   gains: {gains.yaml key: value} overriding the default gains (the keys
#     of ControllerGains().save_yaml, angles in degrees: compensation_limit_deg)
paper_1m:
  target_x_m: 1.0
  target_y_m: 0.0
paper_1_1:
  target_x_m: 1.0
  target_y_m: 1.0
paper_1_1_no_tracking:
  target_x_m: 1.0
  target_y_m: 1.0
  tracking: false
lqr_1_1:
  target_x_m: 1.0
  target_y_m: 1.0
  controller: lqr
free_form_1_1:
  target_x_m: 1.0
  target_y_m: 1.0
  profile: free
heavy_body_1_1:
  target_x_m: 1.0
  target_y_m: 1.0
  plant_scale:
    m_body: 1.2
    I_body: 1.2
slippery_floor_1m:
  target_x_m: 1.0
  target_y_m: 0.0
  plant_scale:
    D_c: 0.5
    D_v: 0.5
softer_balancing_1m:
  target_x_m: 1.0
  target_y_m: 0.0
  gains:
    balance_kp: 4000.0
    balance_kd: 1500.0
