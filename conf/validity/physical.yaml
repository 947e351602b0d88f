# The thesis' rules plus what a real spring leg imposes: it cannot pull at touchdown.
name: physical
min_apex_z: 1.0
max_compression: 0.25
compression: virtual
exclude_pull_at_touchdown: true   # F_r < 0 at touchdown: no real leg can do that
