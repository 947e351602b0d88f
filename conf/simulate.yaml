# `tslip simulate`: a closed-loop run under the PD + LQR gait controller (Fig. 3.8).
defaults:
  - _self_
  - model: cpp
  - integrator: default
  - gait: default

x0:                # the thesis' example (3.4.2)
  z: 1.4           # m
  xd: 2.91         # m/s
  theta_deg: 20.0
  thetadot_deg: 100.0
strides: 20        # run this many strides, or
duration: null     # this many seconds (set strides: null)
out: results/simulate
