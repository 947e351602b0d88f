# tslip simulate model=embedded controller=lqr (conf/controller/base.yaml)
defaults:
  - base
name: lqr
