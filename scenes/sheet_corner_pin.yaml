# Thesis Fig. 15: a sheet pinned at one vertex swings down and hangs; the force histogram's
# compression and equalisation reveal the force variation near the pin.
name: sheet_corner_pin
description: Sheet pinned at one corner vertex (Fig. 15)
duration: 3.0                   # [s]
mesh:
  generator: sheet
  width: 1.0                    # [m]
  height: 1.0                   # [m]
  columns: 15
  rows: 15
  translate: [-0.5, -0.5, 2.0]  # [m]
globals:
  gravity: [0.0, 0.0, -9.81]    # [m/s^2]
  time_step: 0.01               # [s]
  total_mass: 0.5               # [kg]
  integrator: implicit
experiments:
  - {name: sheet, membrane_stiffness: 20000.0, membrane_damping: 2.0, bending_stiffness: 0.02, bending_damping: 0.005, bending_model: discrete_shells}
pins:
  - {vertex: 224}               # the corner at (0.5, 0.5)
bounds:
  lower: [-3.0, -3.0, 0.0]      # [m]
  upper: [3.0, 3.0, 4.0]        # [m]
