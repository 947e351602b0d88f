# `tslip control`: the embedded model's controllers beside the LQR on the numerical plant
# (issue 11 §4, tslip.control_study). The controllers share conf/controller/base.yaml.
defaults:
  - _self_
  - model: embedded
  - integrator: default
  - controller: base

controllers:       # which to compare
  lqr: true
  deadbeat_approx: true
  deadbeat_approx_open: true   # deadbeat_approx with feedback=false
  deadbeat_numerical: true
  mpc: true
tolerance: 0.01    # converged / stable: ||X - X*|| / ||X*|| below this (thesis 3.4.2)
convergence:       # random apex states toward X*
  starts: 1000
  strides: 20
  seed: 1
  z: [1.1, 1.6]              # m
  xd: [2.0, 6.0]             # m/s
  theta_deg: [-10.0, 10.0]
  thetadot_deg: [-50.0, 50.0]
basin:             # 100 x 100 initial (z, xd), theta = thetadot = 0 (Fig. 3.9 a)
  z: {start: 1.05, stop: 2.04, step: 0.01}
  xd: {start: 0.1, stop: 7.03, step: 0.07}
  strides: 30      # about 18 s of running (the thesis runs 30 s)
speed:             # xd* steps every `hold` strides at z*
  z: 1.2301
  xd_sequence: "3 4 5 4"
  hold: 6
mismatch:
  mass: [0.9, 1.1]           # the plant's mass over the controllers' model's
  starts: 100                # random starts (seed below) for the mass runs; also push runs
  strides: 30
  seed: 2
  push:                      # uniform apex pushes each stride, from X*
    z: 0.02                  # m
    xd: 0.1                  # m/s
    theta_deg: 2.0
    thetadot_deg: 10.0
timing:            # single-row runs, each decision timed
  starts: 5
  strides: 20
approximation:     # the extended map against the numerical one (Table 6.2 style)
  z: {values: [1.2, 1.6]}
  xd: {values: [2.0, 4.0, 6.0]}
  alpha_rel: {values: [-0.1, 0.0, 0.1]}
  kv: {values: [12000.0, 20000.0, 28000.0]}
  kv_d: {values: [12000.0, 20000.0, 28000.0]}
n_jobs: 1
out: results/control
