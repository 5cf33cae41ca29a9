"""Gesture training: prompted recording sessions on a rig, stored recordings and their
epochs, and template sets built from them for the recogniser."""
