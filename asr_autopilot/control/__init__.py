"""Control: the 3-DOF model (eqs. 3-9), its linearisation, the incremental MPC (eqs.
10-13) with the adaptive weights (eqs. 14-17), thrust allocation (eq. 7), the PWM map,
and the chain that runs them once per step. Pure: arrays in, arrays out."""
