# tslip simulate model=embedded controller=mpc (conf/controller/base.yaml)
defaults:
  - base
name: mpc
