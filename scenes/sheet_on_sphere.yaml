# Thesis Fig. 10: a sheet falls onto a sphere and drapes over it; the vertices touching the
# sphere are constrained along the sphere's normal, those on the floor along z. Two
# experiments compare the thesis's spring bending with Discrete Shells.
name: sheet_on_sphere
description: Sheet draped over a sphere (Fig. 10)
duration: 3.0                   # [s]
mesh:
  generator: sheet
  width: 1.4                    # [m]
  height: 1.4                   # [m]
  columns: 21
  diagonal: alternate
  translate: [-0.7, -0.7, 1.0]  # [m]
globals:
  gravity: [0.0, 0.0, -9.81]    # [m/s^2]
  time_step: 0.01               # [s]
  total_mass: 0.5               # [kg]
  integrator: implicit
experiments:
  - {name: springs, membrane_stiffness: 10000.0, membrane_damping: 1.0, bending_stiffness: 50.0, bending_damping: 0.1, bending_model: spring}
  - {name: shells,  membrane_stiffness: 10000.0, membrane_damping: 1.0, bending_stiffness: 0.05, bending_damping: 0.005, bending_model: discrete_shells}
colliders:
  - {name: ball, shape: sphere, center: [0.0, 0.0, 0.4], radius: 0.4}    # [m]
bounds:
  lower: [-3.0, -3.0, 0.0]      # [m]
  upper: [3.0, 3.0, 4.0]        # [m]
display:
  spacing: [1.8, 0.0, 0.0]      # [m]
