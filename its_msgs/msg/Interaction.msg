# One user request as the simulation carried it out, published on /its/interactions so that a
# recording holds every interaction with the frame it took effect at (thesis 7).

string KIND_PLAY="play"
string KIND_PAUSE="pause"
string KIND_STEP="step"
string KIND_RESET="reset"
string KIND_PIN="pin"
string KIND_UNPIN="unpin"
string KIND_DRAG_START="drag_start"
string KIND_DRAG_MOVE="drag_move"
string KIND_DRAG_END="drag_end"
string KIND_SET_PARAMETER="set_parameter"
string KIND_LOAD_SCENE="load_scene"
string KIND_RESTORE="restore"

std_msgs/Header header   # stamp: simulation time at which the interaction took effect
uint64 sequence          # 0-based number of this interaction since the node started
uint64 frame             # frames stepped before it took effect; frame + 1 is the first with it
string kind              # one of the KIND_* values
string experiment        # experiment the request named, empty for all
int64 vertex             # vertex index, -1 where none applies
uint8 dof_mask           # pin: bit 0 = x, bit 1 = y, bit 2 = z removed
float64[3] point         # drag target [m]
float64 stiffness        # drag spring constant [N/m]
string name              # set_parameter: parameter name; load_scene: the scene path
string value             # set_parameter: the new value, YAML; restore: how (history or states)

string session  # the ITS system this belongs to: its_sim names one when it starts (its launch); readers drop what another names
