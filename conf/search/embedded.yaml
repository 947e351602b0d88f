# The same ranges for the embedded model, whose fixed points also lean (section 6.2.2), over
# the k_v of Table 6.1 (the thesis makes k_v a control input): one chunk per (k_v, alpha).
z: {start: 0.8, stop: 2.0, step: 0.05}           # m
xd: {start: 0.1, stop: 7.5, step: 0.1}           # m/s
theta_deg: {start: -10.0, stop: 10.0, step: 2.5} # deg
alpha_deg: {start: 91.0, stop: 120.0, step: 1.0}
kv: {start: 8.0, stop: 32.0, step: 4.0}          # kN/m: one search per virtual stiffness
