# Ego's capabilities, shared by every service that plans with them (model:
# giveway/runtime/vehicle.py; table and reasons: giveway/runtime/README.md). Override one for
# a service with --set vehicle.KEY=VALUE, or with a `vehicle:` section in its --params file.
max_speed: 8.33        # [m/s] 30 km/h, urban yield areas and roundabouts
max_accel: 1.0         # [m/s²]
comfort_decel: 2.5     # [m/s²]
max_jerk: 1.5          # [m/s³]
emergency_decel: 6.0   # [m/s²]
