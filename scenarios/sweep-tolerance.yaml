# Open-loop energy drift of the modified (MM) and conventional (CM) models against the
# solver's relative tolerance: the paper's free response (scenarios/paper-open-loop.yaml,
# 100 s), integrated by solve_ivp (DOP853) once per (model, rtol). MM conserves energy, so
# its drift falls with rtol down to rounding; CM's drift is physical (its missing term does
# work) and stays at ~0.5 % of E0 whatever the tolerance.
name: sweep-tolerance
title: "Open-loop energy drift of MM and CM against solver rtol"
base: paper-open-loop.yaml
case: MM
simulation:
  path: single            # solve_ivp per case: what is varied is the solver's tolerance
  chunk_size: 1
grid:
  model: [modified, conventional]
  integration.rtol: {log: [1.0e-12, 1.0e-4], num: 9}
  integration.atol: [1.0e-14]   # so that rtol, not atol, sets the step
success: {metric: energy_max_rel_drift, below: 1.0e-6}
report:
  curves:
    - {x: integration.rtol, y: energy_max_rel_drift, group: model, logx: true, logy: true}
    - {x: integration.rtol, y: nfev, group: model, logx: true, logy: true}
  heatmaps:
    - {x: integration.rtol, y: model, value: energy_max_rel_drift}
