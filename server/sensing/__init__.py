"""Sensing: attitude (roll, pitch) from accelerometer + gyroscope, neutral calibration,
and resampling of the watch's irregular samples to the recognizer's fixed rate."""
