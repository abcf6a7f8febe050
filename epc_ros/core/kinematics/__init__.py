"""Vehicle kinematics: the Scooter's wheel geometry, ICR and steering; joint names."""
