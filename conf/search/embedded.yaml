# The same ranges for the embedded model, whose fixed points also lean (section 6.2.2).
z: {start: 0.8, stop: 2.0, step: 0.05}           # m
xd: {start: 0.1, stop: 7.5, step: 0.1}           # m/s
theta_deg: {start: -10.0, stop: 10.0, step: 2.5} # deg
alpha_deg: {start: 91.0, stop: 120.0, step: 1.0}
kv: {values: [20.0]}                             # kN/m: one search per virtual stiffness
