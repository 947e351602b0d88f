# The subgrid of the mass sweep (`tslip mass-sweep`): every Table 6.1 range, coarser.
# 14 x 5 x 5 x 2 x 7 x 7 = 34,300 points per mass. Units as table6_1.yaml.
z: {start: 1.1, stop: 5.0, step: 0.3}
xd: {start: 0.0, stop: 8.0, step: 2.0}
theta: {start: -10.0, stop: 10.0, step: 5.0}
thetadot: {values: [0.0, 15.0]}
alpha_rel: {start: -0.4, stop: 0.2, step: 0.1}
kv: {start: 8.0, stop: 32.0, step: 4.0}
