# An ExperimentState packed for keeping: what `its record --store packed` writes in place of each
# ExperimentState on /its/experiments/<name>/state (never published live; ITS readers unpack it).
# Its vertex arrays are packed as the analysis node's cache packs them, about half the bytes:
# positions as uint16 steps across the frame's bounding box, the other vectors as IEEE
# half-precision floats (their bits as uint16) of the vector times a power of two.

ExperimentState state          # every field but its five vertex arrays, which are empty

# vertex i's coordinate k [m] = position_origin[k] + positions[3 i + k] * position_step[k]
float64[3] position_origin     # the frame's bounding box, lower corner [m]
float64[3] position_step       # the box's size / 65535, per coordinate [m]
uint16[] positions             # 3 x vertex_count steps

# value = half(bits) / scale; scale is a power of two putting the frame's largest near 2^14.
# A force array is empty when the state carried none.
float64 velocity_scale         # scale of the velocities
uint16[] velocities            # [m/s], 3 x vertex_count
float64 membrane_force_scale   # scale of the membrane forces
uint16[] membrane_force        # [N]
float64 bending_force_scale    # scale of the bending forces
uint16[] bending_force         # [N]
float64 total_force_scale      # scale of the total forces
uint16[] total_force           # [N]
