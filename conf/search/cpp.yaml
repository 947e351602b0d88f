# The thesis' search ranges (section 3.4.1): 0.8 < z < 2 m, 0 < xd < 7.5 m/s, theta = 0,
# 91 < alpha < 120 deg. One fixed point per z on each curve; xd is the coarse scan that seeds
# brentq.
z: {start: 0.8, stop: 2.0, step: 0.05}           # m
xd: {start: 0.1, stop: 7.5, step: 0.1}           # m/s
theta_deg: {values: [0.0]}                       # CPP fixed points have theta = 0
alpha_deg: {values: [91, 92, 93, 94, 95, 96, 97, 98, 99, 100, 101, 102, 103, 104, 105, 106, 107,
                    108, 109, 109.8, 110, 111, 112, 113, 114, 115, 116, 117, 118, 119, 120]}
kv: {values: [20.0]}                             # kN/m: unused by the cpp model
