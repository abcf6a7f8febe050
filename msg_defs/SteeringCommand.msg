# The Scooter's controller output: a passive vehicle has no commanded speed, only where its
# wheels point.

std_msgs/Header header     # frame_id: the base frame
float64 front_wheel_angle  # rad, front steering wheel angle relative to the base x axis
float64 curvature          # 1/m, curvature sigma of the tracked (front wheel) point's path
bool immobilize            # true: splay the wheels so no rigid motion fits them (a brake)
float64 splay_fraction     # [0, 1]: each wheel this fraction of the way from rolling (phi,
                           # curvature) to the splay pose: a graded brake; 1 as immobilize
