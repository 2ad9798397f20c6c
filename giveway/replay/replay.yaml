# giveway replay: how ego drives a recorded drive and how the referee judges it (model:
# giveway/replay/params.py; table and reasons: giveway/replay/README.md).
step_length: 0.1        # [s] the recordings' 10 Hz
match_distance: 2.5     # [m]
match_heading: 0.7854   # [rad] 45°
stopped_speed: 0.05     # [m/s]
stop_speed: 0.5         # [m/s]
stop_window: 3.0        # [m]
past_line: 2.0          # [m]
arrival_tie: 1.0        # [s]
junction_radius: 30.0   # [m]
pet_threshold: 1.0      # [s]
deadlock_after: 60.0    # [s]
