# The state of one experiment at one simulation frame. Published on
# /its/experiments/<name>/state once per frame. Vertex arrays are xyz interleaved,
# 3 x vertex_count float32 values, vertex order as in MeshTopology.

std_msgs/Header header       # stamp: simulation time of this frame; frame_id: "world"
string experiment            # experiment name, as in the scene file
uint32 experiment_index      # 0-based position of the experiment in the scene
uint64 frame                 # frame index since the last reset or scene load, 0-based
uint64 interaction_count     # interactions carried out before this frame was published (see Interaction.sequence)
float64 sim_time             # simulation time since the last reset [s]
float64 time_step            # the experiment's current (adaptive) time step [s]
float64 requested_time_step  # the time step asked for [s]

float32[] positions          # vertex positions, world frame [m]
float32[] velocities         # vertex velocities [m/s]
float32[] membrane_force     # membrane (edge spring) force on each vertex [N]; empty unless asked for
float32[] bending_force      # bending force on each vertex [N]; empty unless asked for
float32[] total_force        # all forces on each vertex incl. gravity, drag, damping [N]; empty unless asked for

# Status of the steps taken since the previous frame
bool diverged                # the adaptive step reached its floor and still exceeded its bounds
bool paused                  # the simulation is paused (this frame was produced by a single step or is a repeat)
uint32 step_count            # integrator steps taken to advance to this frame (>1 when the step was cut)
uint32 rejected_step_count   # steps rejected and retried with half the step since the previous frame
uint32 cg_iterations         # CG iterations of the last implicit solve (0 for explicit)
float64 cg_residual          # relative residual |S(b - A dv)| / |S b| of the last implicit solve [1]
bool cg_converged            # the last implicit solve reached its tolerance

# Constraints in force at this frame
uint32[] constrained_vertices  # vertices with removed degrees of freedom (pins), ascending
uint8[] constrained_dof_masks  # per constrained vertex: bit 0 = x, bit 1 = y, bit 2 = z removed; 7 = fully pinned
uint32 contact_count           # vertices constrained by a collider or world bound contact
int64 drag_vertex              # vertex held by the drag spring, -1 if none
float64[3] drag_target         # the drag spring's fixed end in this experiment's frame [m]

ExperimentParameters parameters  # everything this frame was stepped with

string session  # the ITS system this belongs to: its_sim names one when it starts (its launch); readers drop what another names
