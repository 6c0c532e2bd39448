# The Scordelis-Lo roof (MacNeal & Harder 1985), dropped under its own weight, with each of the
# three membrane models side by side: the thesis's edge springs, Discrete Shells' edge-length
# and area energies, and St. Venant-Kirchhoff triangles. One material (E, nu, t; the plate's own
# bending, shape_operator, the default for a material given by its constants), rigid diaphragms at both curved ends (pins with dof yz), the
# mid-span's axial slide held (dof x). The static answer at the middle of a free edge is a drop
# of 0.3024 m; make bench solves it statically on finer meshes (docs/benchmarks/accuracy.md).
name: scordelis_lo_roof
description: Scordelis-Lo roof under self-weight, three membrane models
duration: 4.0                  # [s]
mesh:
  generator: cylindrical_panel
  radius: 25.0                 # [m]
  length: 50.0                 # [m]
  angle: 80.0                  # [deg] the arc, about the top
  along: 17
  across: 9
globals:
  gravity: [0.0, 0.0, -9.81]   # [m/s^2]
  density: 36.7                # [kg/m^3] with t = 0.25 m: 90 N/m^2 of self-weight
  time_step: 0.016666666666666666  # [s]
  max_position_change: 0.5     # [m]
  integrator: implicit
experiments:                   # E = 4.32e8 Pa, nu = 0, t = 0.25 m; Rayleigh damping 0.05 s
  - {name: springs, membrane_model: spring, membrane_stiffness: 9.353e7, membrane_damping: 4.68e6,
     young_modulus: 4.32e8, poisson_ratio: 0.0, thickness: 0.25, bending_damping: 100.0}
  - {name: discrete_shells, membrane_model: discrete_shells, membrane_damping: 0.05,
     young_modulus: 4.32e8, poisson_ratio: 0.0, thickness: 0.25, bending_damping: 100.0}
  - {name: stvk, membrane_model: stvk, membrane_damping: 0.05,
     young_modulus: 4.32e8, poisson_ratio: 0.0, thickness: 0.25, bending_damping: 100.0}
pins:
  - {vertex: 0, dof: yz}
  - {vertex: 16, dof: yz}
  - {vertex: 17, dof: yz}
  - {vertex: 33, dof: yz}
  - {vertex: 34, dof: yz}
  - {vertex: 50, dof: yz}
  - {vertex: 51, dof: yz}
  - {vertex: 67, dof: yz}
  - {vertex: 68, dof: yz}
  - {vertex: 84, dof: yz}
  - {vertex: 85, dof: yz}
  - {vertex: 101, dof: yz}
  - {vertex: 102, dof: yz}
  - {vertex: 118, dof: yz}
  - {vertex: 119, dof: yz}
  - {vertex: 135, dof: yz}
  - {vertex: 136, dof: yz}
  - {vertex: 152, dof: yz}
  - {vertex: 8, dof: x}
  - {vertex: 25, dof: x}
  - {vertex: 42, dof: x}
  - {vertex: 59, dof: x}
  - {vertex: 76, dof: x}
  - {vertex: 93, dof: x}
  - {vertex: 110, dof: x}
  - {vertex: 127, dof: x}
  - {vertex: 144, dof: x}
display: {spacing: [0.0, 40.0, 0.0]}  # [m] side by side across the arc
