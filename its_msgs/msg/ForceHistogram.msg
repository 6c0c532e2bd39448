# A force-magnitude histogram and the segment of every vertex (thesis 3.3.1, 4.3.1, 4.3.2).
# Published per experiment on /its/experiments/<name>/histogram for every frame shown.

uint8 FORCE_MEMBRANE=0
uint8 FORCE_BENDING=1
uint8 FORCE_TOTAL=2

uint8 MODE_FIXED=0        # segments of equal width between the range values
uint8 MODE_COMPRESSED=1   # equal widths, range adjusted by the boundary compression of 4.3.1
uint8 MODE_EQUALIZED=2    # segments from the cumulative distribution (Fig. 6), unequal widths

uint8 SCOPE_FRAME=0       # values of the frame shown
uint8 SCOPE_CACHE=1       # values of every frame in the cache

std_msgs/Header header    # stamp: simulation time of the frame shown
string experiment         # experiment whose vertex_segments these are
bool all_experiments      # true: the counts include every experiment's values, false: this one's
uint64 frame              # frame index of the frame shown
uint8 force               # one of the FORCE_* values
uint8 mode                # one of the MODE_* values
uint8 scope               # one of the SCOPE_* values
float64 minimum           # lower range value [N]; values at or below fall into segment 0
float64 maximum           # upper range value [N]; values at or above fall into the last segment
float64[] boundaries      # segment boundaries [N], segment_count + 1 values, ascending
uint32[] counts           # number of values in each segment, segment_count values
uint16[] vertex_segments  # segment index of each vertex of this experiment, vertex_count values

string session  # the ITS system this belongs to: its_sim names one when it starts (its launch); readers drop what another names
