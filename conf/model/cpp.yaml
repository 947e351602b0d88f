# Chapter 3: physical spring-damper leg (eq. 2.3) with the CPP + PD hip torque (eqs. 3.1-3.2).
# Physical values: Table 2.2. The fixed-point search uses d = Kp = Kd = 0 (section 3.4.1).
name: cpp
m: 80.0        # kg
J: 5.0         # kg m^2
g: 9.8         # m/s^2
d_hip: 0.1     # m
r0: 1.0        # m
k: 20000.0     # N/m
damping: 0.0   # N s/m
kp: 0.0        # N m/rad
kd: 0.0        # N m s/rad
theta_ref: 0.0 # rad
kv: 20000.0    # N/m (unused by this model)
