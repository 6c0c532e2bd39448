# All colliders of the scene. Published on /its/colliders with transient_local durability
# whenever one is moved, switched, added or the scene is loaded.

std_msgs/Header header   # stamp: simulation time of the change
Collider[] colliders     # every collider, enabled or not

string session  # the ITS system this belongs to: its_sim names one when it starts (its launch); readers drop what another names
