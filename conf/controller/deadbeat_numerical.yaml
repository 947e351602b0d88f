# tslip simulate model=embedded controller=deadbeat_numerical (conf/controller/base.yaml)
defaults:
  - base
name: deadbeat_numerical
