name: old_layout
mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 4, translate: [0, 0, 1.0]}
duration: 0.1
globals: {time_step: 0.01, total_mass: 0.5}
experiments:
  - {name: springs, membrane_stiffness: 2000.0, bending_stiffness: 20.0, bending_model: spring}
  - {name: shells, membrane_stiffness: 2000.0, bending_stiffness: 0.05}
pins:
  - {vertex: 0}
colliders:
  - {name: ball, shape: sphere, center: [0.5, 0.5, 0.3], radius: 0.3, enabled: false}
