"""Gesture recognition by template matching: templates built from example epochs,
a streaming spotter, the synthetic wrist model behind the starter templates."""
