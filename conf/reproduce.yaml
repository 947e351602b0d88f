# `tslip reproduce preset=ci|full`: every stage into results/<preset>/, then the report.
defaults:
  - _self_
  - preset: ci
out: null              # default: results/<preset name>
