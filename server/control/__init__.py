"""Control: the mode state machine, the wrist-to-velocity mapping, the safety layer,
and the rig's control loop (the one part here that does I/O)."""
