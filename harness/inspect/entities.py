"""Entity paths of an episode.rrd: one place, shared by the recorder, its blueprint and its readers.

World frame z up (MuJoCo, REP-103), metres; timeline "sim_time" (seconds of sim time, camera samples at
their camera-clock stamps, as in gt.tum).
"""

TIMELINE = "sim_time"

WORLD = "world"
SCENE = "world/scene"            # static geometry of the world-welded bodies, by primitive kind
CEILING = "world/ceiling"        # the ceiling, apart: hidden in the blueprint's world view
BODIES = "world/bodies"          # world/bodies/<body name>: timed Transform3D, static geoms below it
CAMERA = "world/camera"          # ground-truth pose of the left optical frame (timed) + Pinhole
CAMERA_RGB = "world/camera/rgb"  # JPEG
CAMERA_DEPTH = "world/camera/depth"  # 16-bit PNG, millimetres (the noise-free render)
GT_PATH = "world/gt_path"        # static line strip of gt.tum
SLAM = "world/slam"              # the SLAM system's world, placed by its first pose on the ground truth
ONLINE = "world/slam/online"     # timed Transform3D = est_online.tum
FINAL = "world/slam/final"       # timed Transform3D = est_final.tum
ONLINE_PATH = "world/slam/online_path"
FINAL_PATH = "world/slam/final_path"
MAP_POINTS = "world/slam/map"    # the system's landmarks after finish(), when it exposes them
PLAN = "world/plan"              # the task's route (tour) or start and goals (pointnav), world xy
OCCUPANCY = "world/occupancy"    # the scene's free-space grid (ground truth), static
NAV = "world/nav"                # the navigator's start frame, placed where the online estimate puts it
NAV_GRID = "world/nav/occupancy" # the navigator's own occupancy grid (timed, 1 Hz), textured floor quad
NAV_PLAN = "world/nav/plan"      # the navigator's current plan (timed: logged when it changes)

ERROR = "plots/error"            # plots/error/online_position_m, plots/error/online_rotation_deg
STATUS = "plots/status"
IMU_GYRO = "plots/imu/gyro"
IMU_ACCEL = "plots/imu/accel"
METRICS = "info/metrics"
EVENTS = "info/events"
