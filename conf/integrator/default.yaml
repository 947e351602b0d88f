# Compiled DOP853 ground truth (tslip.integrator). These keep the next apex, the liftoff state
# and the stance time within ~2e-9 relative of solve_ivp DOP853 at rtol 1e-11.
rtol: 3.0e-10
atol: 1.0e-12
t_max: 5.0     # s, longest stance before the point is "no_liftoff"
