# The approximate map (chapter 5, tslip.approximation).
touchdown_pitch: touchdown   # touchdown: the state of eq. 5.24 places the toe (NOTES §3);
                             # apex: the apex pitch theta_a does (the earlier reading)
