# @package _global_
# Fig. 6.6: alpha and theta swept around the embedded fixed point X* = (1.2301, 4.1611, 0, 0)
# with k_v = 20 kN/m, alpha = 113 deg + alpha_rel (the fixed point's alpha_n, section 6.2.1).
# 21 x 41 = 861 points. Run: tslip sweep grid=fig6_6 out=<run>/../fig6_6
grid:
  z: {values: [1.2301]}
  xd: {values: [4.1611]}
  theta: {start: -10.0, stop: 10.0, step: 1.0}
  thetadot: {values: [0.0]}
  alpha_rel: {start: -0.2, stop: 0.2, step: 0.01}
  kv: {values: [20.0]}
neutral:
  definition: fixed
  fixed_deg: 113.0
