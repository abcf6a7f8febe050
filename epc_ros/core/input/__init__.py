"""Operator input shaping: joystick and force/torque to the user intent."""
