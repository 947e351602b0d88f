# tslip simulate model=embedded controller=deadbeat_approx (conf/controller/base.yaml)
defaults:
  - base
name: deadbeat_approx
