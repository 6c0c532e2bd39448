# What the simulation node its_sim tells the other simulation nodes of a scene whose
# experiments are shared among several (its sim --part J --sim-nodes N, node its_sim_J): the
# requests it carried out, then the frame to reach. Published on /its/parts/command; each part
# answers every command on /its/parts/report, and no frame is stepped before all have answered
# the last one, so that every experiment sees a pin, a drag or a parameter change in the same
# frame (thesis 4.2.3) and the frames stay in lock step.

uint64 sequence              # 0-based number of this command since its_sim started
Interaction[] interactions   # carried out in this order (as on /its/interactions)
ExperimentState[] states     # a restore from states among them: every experiment's state
uint64 frame                 # then step until this frame
bool publish                 # publish the frame even when it was not stepped (it changed)
bool report_anchors          # a grab among them: report the grabbed vertex's positions
int64 anchors_for            # sequence of the grab (drag_start) drag_anchors belong to; -1: none
float64[] drag_anchors       # that grab's vertex position in every experiment, xyz [m]
uint32 catch_up              # 0: for every part; J: only for part J, started again after it was
                             # lost: the whole interaction log and the states of the last frame it
                             # published (a restore), then the session's frame (its sequence is
                             # the latest command's: it answers that)

string session  # the ITS system this belongs to: its_sim names one when it starts (its launch); readers drop what another names
