# Closed, self-crossing lemniscate of Gerono around the origin: 12 m long, 6 m wide.
kind: figure_eight
half_length_m: 6.0
center_xy: [0.0, 0.0]
heading_rad: 0.0
right_lobe_clockwise: true
