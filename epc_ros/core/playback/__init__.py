"""Bag playback timing: which topics play and when."""
