# A tiny grid for tests: 2 x 2 x 2 x 2 x 3 x 1 = 48 points.
# Units: z m, xd m/s, theta deg, thetadot deg/s, alpha_rel rad, kv kN/m.
z: {values: [1.2301, 2.0]}
xd: {values: [2.0, 4.1611]}
theta: {values: [0.0, 5.0]}
thetadot: {values: [0.0, 15.0]}
alpha_rel: {values: [-0.1, 0.0, 0.1]}
kv: {values: [20.0]}
