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
  Pass (balanced) asks for |gamma(10 s)| < 0.01 rad, and 10 s is short for this controller:
  on the sliding surface the tilt decays as exp(-0.4 t), and the paper's own start (pi/4 at
  rest, the cross) enters 0.01 rad only at 11.2 s. Re-run to 30 s, 9886 of the 10,000 starts
  are balanced. The outcome map separates what a red balanced cell hides: starts still
  converging at 10 s (recovering) from starts that fell. Most of the starts outside the
  diagonal band do come back in this simulation, but only after swinging past horizontal:
  max |gamma| reaches a median of 2.56 rad, just short of the controller's domain edge
  (X_u vanishes at 2.58 rad), with peak wheel torques of median 124 N m against at most
  11.7 N m for the starts that stay upright. The simulation has no floor and no torque
  limit; a real chassis would have hit the ground, so these count as lost.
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
