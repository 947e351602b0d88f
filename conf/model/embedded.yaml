# Chapter 4: CPP + PD hip torque with the radial embedding of an undamped spring-mass
# template of stiffness kv (r0v = r_v at touchdown). Physical values: Table 2.2.
name: embedded
m: 80.0        # kg
J: 5.0         # kg m^2
g: 9.8         # m/s^2
d_hip: 0.1     # m
r0: 1.0        # m
k: 20000.0     # N/m (no effect on the motion once embedded)
damping: 0.0   # N s/m (no effect on the motion once embedded)
kp: 0.0        # N m/rad, PD pitch law (eq. 3.2), stance only
kd: 0.0        # N m s/rad
theta_ref: 0.0 # rad
kv: 20000.0    # N/m, virtual stiffness (eq. 4.4)
