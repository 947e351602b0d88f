# The embedded model's controllers (issue 11, tslip.controllers): inputs u = (alpha, kv, kv_d),
# the touchdown angle and the template stiffness in compression (k_v,c) and after the bottom
# event (k_v,d). Pick one with controller=lqr|deadbeat_approx|deadbeat_numerical|mpc.
name: null
pd:                  # the plant's stance PD pitch law (eq. 3.2); the same "high gain" as conf/gait
  kp: 5000.0         # N m/rad
  kd: 300.0          # N m s/rad
fixed_point:         # X* = (z, xd, 0, 0) of Fig. 6.6: the LQR's design point, alpha_n, default target
  z: 1.2301          # m
  xd: 4.1611         # m/s
bounds:
  alpha_rel: [-0.1, 0.2]       # rad, alpha - alpha_n(X*): the top of Table 6.1's alpha_rel range;
                               # below -0.1 the template pulls at touchdown at these speeds and the
                               # approximate map (which has no such limit) proposes strides that fall
  kv: [8000.0, 32000.0]        # N/m, k_v,c: Table 6.1's range
  kv_d: [8000.0, 32000.0]      # N/m, k_v,d
approx:              # the approximate map of deadbeat_approx and mpc
  method: arslan     # none | saranli | arslan
  touchdown_pitch: touchdown
feedback: true       # bias correction: integrate the one-stride prediction error
feedback_gain: 1.0
horizon: 3           # mpc: strides ahead (5 did worse: the model error compounds)
weights:
  least_norm: 1.0e-4 # mu: ridge on the scaled inputs (least-norm deviation from u*(t))
solver:
  kind: batched      # batched (projected Gauss-Newton over rows) or scipy (least_squares per row)
  max_iter: 30
  xtol: 1.0e-10      # scaled inputs
  fd_step: 1.0e-6    # central differences on the approximate map, scaled inputs
  fd_step_numerical: 3.0e-6    # on the numerical map (its noise is ~1e-10); with central
                               # differences set it too (1e-5 was central's step)
  differences_numerical: forward   # forward | central: the numerical map's Jacobian, 3 strides
                                   # (forward) or 6, in the decisions and in the steady inputs
                                   # u*(t) of lqr and deadbeat_numerical; both land within ~3e-6
                                   # (scaled inputs) of a reference solve, on the same next apex
                                   # (z, xdot) within ~6e-8 (experiments/bench_differences.py)
lqr:                 # central differences of the linearization at (X*, u*)
  step_x: 1.0e-5
  step_u: 1.0e-5     # scaled inputs
reach_tol: 1.0e-6    # a target is reachable when a steady gait within the bounds misses it by less
