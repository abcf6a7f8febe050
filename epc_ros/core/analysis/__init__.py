"""Run and trial analyses (thesis ch. 6): metrics over recorded or simulated series."""
