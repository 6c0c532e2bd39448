# The mesh every experiment of a scene shares. Published once per scene load on /its/topology
# with transient_local durability, so late subscribers and recordings receive it.

std_msgs/Header header     # stamp: when the scene was loaded (simulation time 0)
string scene               # scene name
string mesh_source         # file the mesh came from, or the generator and its arguments
uint32 vertex_count        # number of vertices
uint32[] triangles         # vertex indices, 3 per triangle, counter-clockwise seen from the front
float32[] rest_positions   # rest positions [m], xyz interleaved, 3 x vertex_count
uint32[] edges             # unique edges (membrane springs), 2 vertex indices each, lower index first
float32[] vertex_masses    # lumped mass of each vertex [kg], vertex_count values
float32[3] color           # mesh colour, linear RGB in [0, 1]
string[] experiments       # experiment names in order; state topics are /its/experiments/<name>/state
float64[3] experiment_offsets  # layout: experiment i is displayed shifted by i * offsets [m]
float64[3] world_min       # world bound box, lower corner [m]
float64[3] world_max       # world bound box, upper corner [m]

string session  # the ITS system this belongs to: its_sim names one when it starts (its launch); readers drop what another names
