# Table 6.1 as the full grid (NOTES §3): 40 x 5 x 21 x 2 x 25 x 25 = 5,250,000 points.
# Units: z m, xd m/s, theta deg, thetadot deg/s, alpha_rel rad, kv kN/m.
z: {start: 1.1, stop: 5.0, step: 0.1}
xd: {start: 0.0, stop: 8.0, step: 2.0}
theta: {start: -10.0, stop: 10.0, step: 1.0}
thetadot: {values: [0.0, 15.0]}
alpha_rel: {start: -0.4, stop: 0.2, step: 0.025}
kv: {start: 8.0, stop: 32.0, step: 1.0}
