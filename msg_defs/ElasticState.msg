# One controller tick of the elastic path controller: where the vehicle is relative to the
# guiding path, what the user asked, how elastic the path was and what was commanded.

uint8 GUIDED=0
uint8 ELASTIC=1
uint8 STOPPED=2
uint8 FAULT=3
uint8 MANUAL=4

uint8 METHOD_PATH_NORMAL=1
uint8 METHOD_VEHICLE_NORMAL=2
uint8 METHOD_PROJECTED=3

# Bits of limits_engaged: which saturation acted on this tick.
uint32 LIMIT_TURN_RATE=1
uint32 LIMIT_LATERAL_ACCELERATION=2
uint32 LIMIT_STEERING_ANGLE=4
uint32 LIMIT_STEERING_RATE=8
uint32 LIMIT_SPEED=16
uint32 LIMIT_CURVATURE_SINGULARITY=32
uint32 LIMIT_NO_AUTHORITY=64

# reason_code: why a tick is FAULT or STOPPED, as data (fault_reason says it for a person).
uint8 REASON_NONE=0
uint8 REASON_NO_PATH=1
uint8 REASON_NO_POSE=2
uint8 REASON_POSE_STALE=3
uint8 REASON_POSE_IN_FUTURE=4
uint8 REASON_POSE_NOT_FINITE=5
uint8 REASON_POSE_IMPLAUSIBLE=6
uint8 REASON_ODOMETRY_REJECTED=7
uint8 REASON_NO_INTENT=8
uint8 REASON_INTENT_STALE=9
uint8 REASON_INTENT_IN_FUTURE=10
uint8 REASON_INTENT_NOT_FINITE=11
uint8 REASON_NO_STEERING=12
uint8 REASON_STEERING_STALE=13
uint8 REASON_STEERING_NOT_FINITE=14
uint8 REASON_WAITING_FOR_NEUTRAL=20
uint8 REASON_LOCKED=21
uint8 REASON_INPUT_DISABLED=22
uint8 REASON_END_OF_PATH=23

std_msgs/Header header               # frame_id: the path's frame; stamp: the tick's time
float64 s                            # m, arc length of the projection (unwrapped on closed paths)
float64 y                            # m, signed distance from the path, + = left of the path
float64 heading_error                # rad, vehicle heading - path tangent angle
float64 orientation_error            # rad, Scooter: heading - tangent - desired orientation
float64 curvature                    # 1/m, path curvature at s
float64 speed                        # m/s, vehicle (tracked point) speed
# The elastic factors are the clamped surface [0.1, 0.9] times a ramp from 0 at the threshold
# to 1 at threshold + ramp: any value in [0, 0.9], below 0.1 only on the ramp; near the path
# about 0.5 just above the ramp (default clamps alpha_min 0.1, alpha_max 0.9).
float64 alpha_translation            # elastic factor for y, in [0, alpha_max]
float64 alpha_rotation               # elastic factor for the orientation, in [0, alpha_max]
float64 normal_input                 # the input normal to the path (N or joystick units)
float64 torque_input                 # the handle torque (N*m) used for alpha_rotation
uint8 normal_input_method            # METHOD_* constant
uint8 mode                           # GUIDED, ELASTIC, STOPPED, FAULT or MANUAL
string fault_reason                  # empty unless mode is FAULT or STOPPED
uint8 reason_code                    # REASON_* constant (REASON_NONE unless FAULT or STOPPED)
float64 u_y                          # 1/m, commanded y'' in path length
float64 u_theta                      # rad/m^2, commanded orientation_error''
float64 front_wheel_angle            # rad, Scooter: commanded front wheel angle
float64 curvature_command            # 1/m, Scooter: commanded curvature sigma
float64 turn_rate                    # rad/s, wheelchair: commanded yaw rate
uint32 limits_engaged                # LIMIT_* bits
bool end_of_path                     # true once an open path's end is reached
builtin_interfaces/Time input_stamp  # stamp of the inputs this tick used
