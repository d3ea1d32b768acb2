# Region of attraction of the paper's closed loop (Sect. 3.4): MM plant, the MM-based
# sliding-mode controller with the paper's gains, thetadot_d = 1 rad/s, 1 kHz control.
# The paper's single start gamma0 = pi/4 (at rest) is replaced by a 100 x 100 grid of
# initial tilt and tilt rate: 10,000 cases of 10 s, 10^8 RK4 steps.
# Pass: balanced, |gamma(10 s)| < 0.01 rad.
name: sweep-roa
title: "Region of attraction: initial tilt and tilt rate, MM-based controller on the MM plant"
description: >
  Which initial tilts (gamma0) and tilt rates (gammadot0) the paper's controller brings back
  to upright within 10 s, the robot otherwise at rest at the origin. Fixed-step RK4 at the
  1 kHz control period with the controller's zero-order hold, as in twbr run's closed loop.
base: paper-closed-loop.yaml
case: MM-controller
simulation:
  path: batch
  t_end: 10
  substeps: 1
  backend: auto
  chunk_size: 500
grid:
  initial_state.gamma: {start: -1.5, stop: 1.5, num: 100}
  initial_state.gamma_dot: {start: -4, stop: 4, num: 100}
success: balanced
report:
  heatmaps:
    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: balanced}
    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: outcome}
    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: final_abs_gamma}
    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: settle_time_gamma}
    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: max_abs_gamma}
  success:
    - {x: initial_state.gamma, bins: 100}
