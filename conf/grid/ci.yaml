# A CI-sized grid spanning all six Table 6.1 ranges: 5 x 5 x 3 x 2 x 7 x 3 = 3,150 points.
# Units: z m, xd m/s, theta deg, thetadot deg/s, alpha_rel rad, kv kN/m.
z: {start: 1.1, stop: 5.0, step: 0.975}
xd: {start: 0.0, stop: 8.0, step: 2.0}
theta: {start: -10.0, stop: 10.0, step: 10.0}
thetadot: {values: [0.0, 15.0]}
alpha_rel: {start: -0.4, stop: 0.2, step: 0.1}
kv: {start: 8.0, stop: 32.0, step: 12.0}
