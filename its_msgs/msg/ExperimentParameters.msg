# The parameters one experiment is stepped with at one frame: its own material constants and
# the globals it shares with every other experiment. Carried in every ExperimentState so that a
# cached or recorded frame says exactly what produced it (thesis 3.3.2).

string BENDING_SPRING="spring"                    # linear spring across each pair of adjacent triangles (thesis Fig. 3)
string BENDING_DISCRETE_SHELLS="discrete_shells"  # dihedral-angle bending (Grinspun et al. 2003)
string INTEGRATOR_IMPLICIT="implicit"             # backward Euler, Baraff & Witkin 1998
string INTEGRATOR_EXPLICIT="explicit"             # forward Euler

# Per experiment
float64 membrane_stiffness   # edge spring constant [N/m]
float64 membrane_damping     # edge spring damping along the edge [N s/m]
float64 bending_stiffness    # spring model: [N/m]; discrete_shells model: [N m] (energy k_b (theta - theta0)^2 |e|/h_e)
float64 bending_damping      # spring model: [N s/m]; discrete_shells model: [N m s]
string bending_model         # one of the BENDING_* values

# Globals, the same in every experiment of a scene
string integrator            # one of the INTEGRATOR_* values
float64 requested_time_step  # the time step asked for [s]
bool adaptive_time_step      # true: steps are halved on large changes and regrow (thesis 4.1.4)
float64 total_mass           # mass of the whole mesh, lumped to vertices by area [kg]
float64[3] gravity           # gravitational acceleration, world frame [m/s^2]
