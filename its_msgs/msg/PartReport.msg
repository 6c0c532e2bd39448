# A simulation node stepping part of a scene's experiments (its_sim_J) answers every
# PartCommand on /its/parts/report, and says it is there before the first (see PartCommand).

string node                  # its node name
uint32 part                  # J of its sim --part J
int64 sequence               # the last command carried out, -1 before the first
uint64 frame                 # the frame it has published
uint32 subscribers           # the fewest subscribers any of its state topics has
uint32[] experiments         # the experiments it steps (0-based positions in the scene)
float64[] anchors            # report_anchors: the grabbed vertex in each of them, xyz [m]
string error                 # a command it could not carry out (it stops)

string session               # the session of the commands it carries out; empty before the first
