# Thesis Figs. 13, 14 and 16: a hollow cylinder lying on its side is dropped onto the floor.
# Four experiments: high and low membrane stiffness, each with high and low bending stiffness,
# all with the thesis's spring bending. With low membrane and spring bending the top of the
# cylinder sags and its faces invert (Fig. 16); high membrane stiffness holds the shape.
# Units: m, s, kg, N; stiffness N/m, damping N s/m.
name: cylinder_drop
description: Hollow cylinder dropped on the floor, four membrane/bending settings (Figs. 13-14, 16)
duration: 3.0                   # [s] simulated time of a scripted run (make demo)
mesh:
  generator: cylinder
  radius: 0.3                   # [m]
  length: 1.0                   # [m], along x
  around: 16                    # vertices around
  translate: [-0.5, 0.0, 0.6]   # [m] axis at 0.6 m above the floor
globals:
  gravity: [0.0, 0.0, -9.81]    # [m/s^2]
  time_step: 0.01               # [s] requested step, one frame
  total_mass: 1.0               # [kg]
  integrator: implicit
  adaptive: true
experiments:
  - {name: stiff,          membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 1562.0, bending_damping: 0.5, bending_model: spring}
  - {name: stiff_flexible, membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 195.0,  bending_damping: 0.5, bending_model: spring}
  - {name: soft_stiff,     membrane_stiffness: 1562.0,   membrane_damping: 2.0, bending_stiffness: 1562.0, bending_damping: 0.5, bending_model: spring}
  - {name: soft_flexible,  membrane_stiffness: 1562.0,   membrane_damping: 2.0, bending_stiffness: 195.0,  bending_damping: 0.5, bending_model: spring}
bounds:
  lower: [-3.0, -3.0, 0.0]      # [m] the floor is z = 0
  upper: [3.0, 3.0, 4.0]        # [m]
display:
  spacing: [0.0, 0.9, 0.0]      # [m] experiments side by side along y
