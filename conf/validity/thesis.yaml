# The three exclusion rules of section 6.1 and nothing else (NOTES §3): the default reading.
# Strides whose template leg would pull at touchdown are kept: the thesis has no such rule.
name: thesis
min_apex_z: 1.0              # m: exclude a next apex below 1 m
max_compression: 0.25        # exclude (r0v - min r_v) / r0v above 25 %
compression: virtual         # of the virtual leg (toe -> COM, against r0v = r_v,td)
exclude_pull_at_touchdown: false
