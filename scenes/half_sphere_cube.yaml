# Thesis Fig. 9 (left): a hollow half-sphere falls onto a cube. Membrane and bending constants
# fall together from left to right, kb = km = 100000, 12500, 1562, 195.
name: half_sphere_cube
description: Hollow half-sphere hitting a cube, kb = km decreasing (Fig. 9)
duration: 2.0                   # [s]
mesh:
  generator: half_sphere
  radius: 0.4                   # [m]
  rings: 6                      # rings from the pole to the rim
  translate: [0.0, 0.0, 0.9]    # [m] rim at 0.9 m, open side down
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
colliders:
  - {name: cube, shape: cube, center: [0.0, 0.0, 0.25], half_size: 0.25}   # [m]
  - {name: sphere_a, shape: sphere, center: [1.5, 0.0, 0.3], radius: 0.3, enabled: false}
  - {name: sphere_b, shape: sphere, center: [-1.5, 0.0, 0.3], radius: 0.3, enabled: false}
bounds:
  lower: [-3.0, -3.0, 0.0]      # [m]
  upper: [3.0, 3.0, 4.0]        # [m]
display:
  spacing: [1.2, 0.0, 0.0]      # [m]
