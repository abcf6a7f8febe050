# Slalom along +x: y = A sin(2*pi*x/lambda + phase), for curvature-tracking tests (m, rad).
kind: sine
amplitude_m: 0.5
wavelength_m: 8.0
length_x_m: 24.0
start_xy: [0.0, 0.0]
heading_rad: 0.0
phase_rad: 0.0
