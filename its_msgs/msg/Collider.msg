# One environment collision object (thesis 4.1.3: two spheres and a cube).

uint8 SHAPE_SPHERE=0
uint8 SHAPE_CUBE=1

string name            # collider name, as in the scene file
uint8 shape            # one of the SHAPE_* values
bool enabled           # false: the collider exists but takes no part in collisions and is hidden
float64[3] center      # centre, world frame [m]
float64 size           # sphere: radius [m]; cube: half the edge length [m] (axis aligned)
