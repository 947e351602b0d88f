# The chapter-3 PD + LQR on u = (alpha, d) of the cpp model: the settings are conf/gait.
defaults:
  - base
name: cpp_lqr
