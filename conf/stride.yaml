# `tslip stride`: one stride or a table of strides.
defaults:
  - model: embedded
  - integrator: default
  - _self_
