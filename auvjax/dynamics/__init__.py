"""Fossen's 6-DOF model of an underwater vehicle (any file of auvjax/vehicles/) as pure JAX functions.

Frame convention (one for the whole package, as in the UUV Simulator's Gazebo world):
- world frame: ENU, x East, y North, z **up** (depth is negative z), gravity along -z;
- body frame: FLU (x forward, y left, z up), origin at the centre of gravity (CoG).
The source gives added mass and damping in the FRD (SNAME) body frame; they are converted to
FLU once, as the file is loaded (`auvjax.vehicles.physics.vehicle_params_from_data`), by
conjugation with T = diag(1, -1, -1, 1, -1, -1).

Glossary (Fossen 2021, Ch. 2-8):
- `eta`  (6,) [x, y, z, roll, pitch, yaw]: world position [m] and ZYX Euler angles [rad].
- `nu`   (6,) [u, v, w, p, q, r]: body-frame linear [m/s] and angular [rad/s] velocity.
- `nu_r` (6,) velocity relative to the ocean current, nu - [R^T v_c; 0].
- `tau`  (6,) generalised force [N] and moment [N m] in the body frame.
- `M` = M_RB + M_A, `C` Coriolis-centripetal, `D` damping, `g` restoring forces.
- `R`    (3,3) rotation body -> world; `J` the full kinematic transformation.

Equation of motion (rigid-body terms on nu, hydrodynamic terms on nu_r):
    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau
    eta_dot = J(eta) nu
"""
