# Thesis Figs. 11 and 17: a v-beam pinned along its end at x = 0 hangs under gravity.
# Bending stiffness falls from left to right (kb = 100000, 12500, 1562, 195); the beam loses
# its rigidity as it does. Fig. 17: the two free corners carry different forces because the
# triangulation is not mirror-symmetric (v_beam_symmetric.yaml uses a symmetric one).
name: v_beam_pinned
description: V-beam pinned at one end, decreasing bending stiffness (Figs. 11, 17)
duration: 3.0                   # [s]
mesh:
  generator: v_beam
  width: 0.3                    # [m] unfolded width across both strips
  length: 1.0                   # [m] along x
  angle: 90.0                   # [deg] opening angle of the V
  across: 7                     # vertices across (odd: the crease is a column)
  along: 21                     # vertices along
  diagonal: right               # the thesis's asymmetric triangulation
  translate: [0.0, 0.0, 1.5]    # [m]
globals:
  gravity: [0.0, 0.0, -9.81]    # [m/s^2]
  time_step: 0.01               # [s]
  total_mass: 1.0               # [kg]
  integrator: implicit
experiments:
  - {name: kb_100000, membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 100000.0, bending_damping: 1.0, bending_model: spring}
  - {name: kb_12500,  membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 12500.0,  bending_damping: 1.0, bending_model: spring}
  - {name: kb_1562,   membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 1562.0,   bending_damping: 1.0, bending_model: spring}
  - {name: kb_195,    membrane_stiffness: 100000.0, membrane_damping: 2.0, bending_stiffness: 195.0,    bending_damping: 1.0, bending_model: spring}
pins:                           # the first row (x = 0): vertices 0..6, fully pinned
  - {vertex: 0}
  - {vertex: 1}
  - {vertex: 2}
  - {vertex: 3}
  - {vertex: 4}
  - {vertex: 5}
  - {vertex: 6}
display:
  spacing: [0.0, 0.6, 0.0]      # [m]
