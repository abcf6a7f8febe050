# What the person asks of the vehicle, in the base frame, as the input node shapes it.

uint8 JOYSTICK=0
uint8 FORCE_TORQUE=1

std_msgs/Header header   # frame_id: the base frame the forces are expressed in
uint8 source             # JOYSTICK or FORCE_TORQUE
float64 speed_demand     # joystick: forward axis in [-1, 1]; force/torque: force_x in N
float64 force_x          # forward input (N, or joystick units in [-1, 1])
float64 force_y          # lateral input, + = left (N, or joystick units in [-1, 1])
float64 torque_z         # yaw torque about the handle, + = counter-clockwise (N*m; 0 for joystick)
bool enabled             # false: deadman released, input stale or not yet neutral since start-up
# Deprecated: no node reads it (the controller's elastic_translation.threshold alone decides
# how elastic the path is). Joystick: the lateral axis is outside the deadzone (Table 5.1's X != 0).
bool elastic_requested
