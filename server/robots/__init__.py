"""Robot drivers: the interface the rig drives, and its implementations (sim for now;
p2os and rosbridge implement the same interface)."""
