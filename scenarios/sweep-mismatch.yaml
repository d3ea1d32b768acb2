# Robustness to parameter error: the plant's parameters are off from the controller's by
# seeded random relative errors. For each sample an error size eps ~ U(0, 0.6) is drawn and
# every plant parameter p_i becomes p_i (1 + eps U(-1, 1)); the controller keeps the nominal
# parameters (the paper's MM-based controller, paper gains, gamma0 = pi/4 at rest, 30 s as in the paper's study).
# The report gives the success rate (balanced: |gamma(30 s)| < 0.01 rad) against eps. (At 10 s the nominal case itself is not yet
# inside 0.01 rad: |gamma(10 s)| = 0.016.)
name: sweep-mismatch
title: "Robustness: success rate against the plant-controller parameter error"
description: >
  Pass is balanced, |gamma(30 s)| < 0.01 rad. Below 5 % error most failures are not falls:
  of 174 samples 128 balance, 40 settle at a steady tilt offset (outcome offset: |gamma| held
  within 10 % over the last second) of 0.010 to 0.022 rad (median 0.016), always forward
  (gamma > 0), and 6 fall. The offset comes from the sgn switching, not from a disturbance
  stronger than k3: sampled at 1 kHz, s2 chatters in a two-sample cycle of half-amplitude
  about 0.007 rad/s (nominal plant: s2 within +-0.0069 rad/s, centred on 0). Every such
  cycle centred within +-0.007 rad/s alternates the sign of s2 at every sample, so the
  switching law cannot see where the cycle is centred; the small constant disturbance that
  a parameter error leaves in the s2 dynamics pushes the centre to the edge of that band.
  Measured with the plant's h 1 % above the controller's: over 25-30 s, s2 runs from
  -0.0008 to 0.0137 rad/s about a mean of 0.0064, the mean of sgn(s2) is 0.003 (the
  switching term is nowhere near saturated: the disturbance it balances is ~0.002 rad/s^2,
  against k3 = 0.4), and gamma = mean(s2) / c2 = 0.016 rad, while the robot accelerates at
  0.045 m/s^2 to hold the lean. The offset hardly depends on the error's size (h +0.5 %:
  0.013 rad; +1 to +3 %: 0.016 rad) but on its sign: h (or m_ch) of the plant above the
  controller's, r_w below. With a boundary layer (sat(s/0.05)) the same errors leave 1e-5
  to 4e-5 rad and balance. So the 0.01 rad threshold lies inside sgn's chattering dead band
  (0.017 rad of tilt), and at small errors pass/fail is decided by the sign of the h error:
  with the plant's h above the controller's 40 of 78 balance, below it 88 of 96. At larger
  errors the failures are falls (outcome lost: past horizontal or non-finite).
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
  scatter:
    - {x: rel.params.h, y: final_abs_gamma, logy: true}
  heatmaps:
    - {x: rel.params.h, y: rel.params.m_ch, value: balanced, bins: 12}
    - {x: rel.params.h, y: error_size, value: outcome, bins: 12}
    - {x: rel.params.h, y: error_size, value: final_abs_gamma, bins: 12}
    - {x: error_size, y: rel.params.r_w, value: final_abs_gamma, bins: 12}
