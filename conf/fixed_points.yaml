# `tslip fixed-points`: fixed points of the numerical apex map (sections 3.4.1, 6.2.2).
# Nominal controls during the search: d = Kp = Kd = 0 (the model configs' defaults).
defaults:
  - _self_
  - model: cpp
  - integrator: default
  - search: cpp          # the ranges; search=embedded adds leaning fixed points
  - gait: default        # cpp: the PD + LQR controller whose closed-loop lambda_max Fig. 3.7 shows

threshold: 1.0e-4       # M of eq. 3.8: keep X when ||X - F(X)|| < M
jacobian:               # central differences at a tight tolerance
  step: 1.0e-5
  rtol: 1.0e-12
  atol: 1.0e-14
n_jobs: 1
out: results/fixed_points_${model.name}
