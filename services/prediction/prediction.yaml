# Prediction service defaults (units in brackets; see README.md for why each value).
seed: 0                        # [-] particle filter random generator
particles: 50                  # [count] per track (OpenPlanner uses 50)
horizon: 10.0                  # [s] time horizon of each trajectory
time_step: 0.25                # [s] trajectory point spacing (25 points <= 200; keeps PredictedObjects small)
min_distance: 30.0             # [m] lane sequences reach at least this far
max_modes: 16                  # [count] schema limit MAX_MODES
assoc_distance: 2.5            # [m] about half a lane width plus tracking noise
assoc_heading: 0.8             # [rad] ~46 deg, keeps opposite lanes out
max_candidate_lanes: 4         # [count] junction overlaps rarely exceed 4
grid_cell: 5.0                 # [m] spatial grid of lane segments (2 x assoc_distance)
distance_bucket: 10.0          # [m] lane-sequence cache granularity
forward_heading: 0.35          # [rad] ~20 deg: a branch turning less is "forward"
branch_heading_distance: 15.0  # [m] where the branch heading change is read
sigma_pose: 0.8                # [m] lateral consistency
sigma_heading: 0.2             # [rad] heading consistency
sigma_speed: 0.8               # [m/s] speed consistency
sigma_accel: 1.5               # [m/s²] acceleration consistency
speed_noise: 0.3               # [m/s] per cycle
accel_noise: 0.3               # [m/s²]
relax_time: 1.0                # [s]
max_accel: 3.0                 # [m/s²]
max_decel: 6.0                 # [m/s²]
comfort_decel: 2.0             # [m/s²]
max_lat_accel: 2.5             # [m/s²]
signal_mismatch: 0.1           # [-] an indicator against a mode's next turn: likelihood x 0.1 per cycle
signal_lookahead: 40.0         # [m] indicators speak of the next turn, about 3 s ahead in town
rejuvenation: 0.1              # [-]
track_timeout: 2.0             # [s]
max_yaw_rate: 0.8              # [rad/s]
max_age: 1.0                   # [s]
restart_gap: 5.0               # [s] ObjectLists this far behind the newest, in order, are a restarted source
restart_confirm: 3             # [count] that many of them in order make the restart
publish_v1: false              # [-] v3 only: v1 beside it costs ~2 ms a cycle at 100 agents
publish_v2: false              # [-] v3 only: v2 beside it costs ~1.5 ms a cycle at 100 agents
