# Thesis Fig. 9 (right): a hollow half-torus hangs from its two end rings, kb = km = 100000,
# 12500, 1562, 195 from left to right. The arch is turned upside down (a U) and pinned at the
# rings at its ends.
name: half_torus_hanging
description: Hanging hollow half-torus, kb = km decreasing (Fig. 9)
duration: 2.0                   # [s]
mesh:
  generator: half_torus
  major_radius: 0.4             # [m]
  minor_radius: 0.1             # [m]
  around_major: 15              # rings along the half circle
  around_minor: 10              # vertices around the tube
  rotate: [180.0, 0.0, 0.0]     # [deg] a U, hanging below its ends
  translate: [0.0, 0.0, 1.5]    # [m]
globals:
  gravity: [0.0, 0.0, -9.81]    # [m/s^2]
  time_step: 0.01               # [s]
  total_mass: 1.0               # [kg]
  integrator: implicit
experiments:
  - {name: k_100000, membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 100000.0, bending_damping: 1.0, bending_model: spring}
  - {name: k_12500,  membrane_stiffness: 12500.0,  membrane_damping: 2.0, bending_stiffness: 12500.0,  bending_damping: 1.0, bending_model: spring}
  - {name: k_1562,   membrane_stiffness: 1562.0,   membrane_damping: 2.0, bending_stiffness: 1562.0,   bending_damping: 1.0, bending_model: spring}
  - {name: k_195,    membrane_stiffness: 195.0,    membrane_damping: 2.0, bending_stiffness: 195.0,    bending_damping: 1.0, bending_model: spring}
pins:                           # ring 0 (vertices 0..9) and the last ring (140..149)
  - {vertex: 0}
  - {vertex: 1}
  - {vertex: 2}
  - {vertex: 3}
  - {vertex: 4}
  - {vertex: 5}
  - {vertex: 6}
  - {vertex: 7}
  - {vertex: 8}
  - {vertex: 9}
  - {vertex: 140}
  - {vertex: 141}
  - {vertex: 142}
  - {vertex: 143}
  - {vertex: 144}
  - {vertex: 145}
  - {vertex: 146}
  - {vertex: 147}
  - {vertex: 148}
  - {vertex: 149}
display:
  spacing: [1.2, 0.0, 0.0]      # [m]
