# `tslip basin`: basins of attraction of the gait controller (Fig. 3.9 a-c).
defaults:
  - _self_
  - model: cpp
  - integrator: default
  - gait: default

z: {start: 1.05, stop: 2.04, step: 0.01}       # m, 100 initial apex heights
xd: {start: 0.1, stop: 7.03, step: 0.07}       # m/s, 100 initial speeds
cases:             # (theta_deg, thetadot_deg) of the three panels; cases.b=null drops one
  a: [0.0, 0.0]
  b: [20.0, 0.0]
  c: [0.0, 100.0]
duration: 30.0     # s of running per initial state
tolerance: 0.01    # stable: ||X_last - X*|| / ||X*|| below this
examples: 4        # dashed example apex paths per panel
n_jobs: 1
out: results/basin
