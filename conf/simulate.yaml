# `tslip simulate`: one closed-loop run. The default is the chapter-3 PD + LQR gait controller
# of the cpp model (Fig. 3.8); model=embedded controller=lqr|deadbeat_approx|deadbeat_numerical|mpc
# runs an embedded controller (conf/controller/, tslip.controllers) on the numerical plant.
defaults:
  - _self_
  - model: cpp
  - integrator: default
  - gait: default
  - controller: cpp_lqr

x0:                # the thesis' example (3.4.2)
  z: 1.4           # m
  xd: 2.91         # m/s
  theta_deg: 20.0
  thetadot_deg: 100.0
target:            # embedded controllers: the apex (z, xd) to reach; null: controller.fixed_point
  z: null          # m
  xd: null         # m/s
  xd_sequence: null  # e.g. "3 4 5 4" (m/s): xd* steps through these, `hold` strides each
  hold: 6          # strides per entry of xd_sequence
best_effort: false # true: run toward a target no steady gait within the bounds reaches
strides: 20        # run this many strides, or
duration: null     # this many seconds (set strides: null)
out: results/simulate
