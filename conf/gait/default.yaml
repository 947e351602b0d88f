# The PD + LQR gait controller of thesis 3.3, on the cpp model.
pd:                # stance-only PD pitch law (eq. 3.2), "high gain" (values our choice):
  kp: 5000.0       # N m/rad: w_n = sqrt(Kp dpsi/dtheta / J) ~ 33 rad/s over a 0.19 s stance
  kd: 300.0        # N m s/rad: damping ratio ~ 1
fixed_point:       # X* = (z, xd*, 0, 0); xd* is found as the fixed point at (z, alpha)
  z: 1.2           # m
  alpha_deg: 109.8 # deg, u* = (alpha, damping)
  damping: 0.0     # N s/m
lqr:
  Q: [1.0, 1.0]    # state weights on (z, xd) (eq. 3.4)
  R: 0.0           # no input weight (eqs. 3.4-3.6): the exact deadbeat K = B_S^-1 A_S
linearization:     # central differences for A_S, B_S at a tight integrator tolerance
  step_x: 1.0e-5
  step_alpha: 1.0e-5
  step_d: 1.0e-3
  rtol: 1.0e-12
  atol: 1.0e-14
