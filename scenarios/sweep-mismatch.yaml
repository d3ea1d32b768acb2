# Robustness to parameter error: the plant's parameters are off from the controller's by
# seeded random relative errors. For each sample an error size eps ~ U(0, 0.6) is drawn and
# every plant parameter p_i becomes p_i (1 + eps U(-1, 1)); the controller keeps the nominal
# parameters (the paper's MM-based controller, paper gains, gamma0 = pi/4 at rest, 30 s as in the paper's study).
# The report gives the success rate (balanced: |gamma(30 s)| < 0.01 rad) against eps. (At 10 s the nominal case itself is not yet
# inside 0.01 rad: |gamma(10 s)| = 0.016.)
name: sweep-mismatch
title: "Robustness: success rate against the plant-controller parameter error"
base: paper-closed-loop.yaml
case: MM-controller
simulation:
  path: batch
  t_end: 30
  chunk_size: 250
random:
  seed: 20240601
  samples: 2000
  relative_errors:
    size: {uniform: [0.0, 0.6]}
    keys: [params.m_ch, params.m_w, params.I_xx, params.I_yy, params.I_zz, params.I_1w,
           params.I_2w, params.r_w, params.l, params.h]
success: balanced
report:
  success:
    - {x: error_size, bins: 12}
  heatmaps:
    - {x: rel.params.h, y: rel.params.m_ch, value: balanced, bins: 12}
    - {x: rel.params.h, y: error_size, value: outcome, bins: 12}
    - {x: rel.params.h, y: error_size, value: final_abs_gamma, bins: 12}
    - {x: error_size, y: rel.params.r_w, value: final_abs_gamma, bins: 12}
