"""Robot drivers: the interface the rig drives (base), and its implementations: `sim`
(the simulated P3-AT), `p2os` (Pioneer robots and MobileSim/AMRISim over ARCOS; the
codec in arcos) and `rosbridge` (ROS robots); factory builds one from --robot."""
