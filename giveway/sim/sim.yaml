# Closed-loop simulation defaults (model: giveway/sim/params.py; README.md says why each value).
# --params FILE is merged over them, --set section.key=value overrides one.
bridge:
  step_length: 0.1          # [s] the pipeline's 10 Hz
  lockstep_timeout: 3.0     # [s] wall time per step; far above the pipeline's latency even on a loaded 2-core VM
  startup_timeout: 60.0     # [s] map loading and process start-up on a busy 2-core machine
  stale_brake_decel: 4.0    # [m/s²] firm but below SUMO's emergency decel: fail safe without an emergency
  # stop_decel: ego's comfortable braking, vehicle.comfort_decel (giveway/runtime/vehicle.yaml)
  speed_mode: 39            # [-] safe speed + accel + decel limits (1+2+4), right of way off (bit 3 clear, bit 5 set)
  max_episode_s: 180.0      # [s] above referee.deadlock_s so a deadlock is judged, not cut short
  fov_range: 150.0          # [m] a typical lidar/radar range
  stamp_gap: 1000.0         # [s] far above any track or staleness timeout
referee:
  ttc_threshold: 1.5        # [s] common SSM conflict threshold (SUMO's own default is 3 s, too lax for junctions)
  drac_threshold: 4.5       # [m/s²] a foe would need more than a car's normal braking (SUMO's decel 4.5)
  pet_threshold: 1.0        # [s] PET below 1 s is a serious crossing conflict
  disturb_decel: 3.0        # [m/s²] harder than SUMO's normal 4.5 m/s² cap would be emergency; 3 is clearly "had to brake"
  disturb_range: 60.0       # [m] about 4 s at 50 km/h: the approach a priority driver reacts on
  disturb_headway: 2.0      # [s] a follower farther behind ego than this, and not closing in, brakes for something else
  area_exit_distance: 20.0  # [m] a merging ego still blocks the target lane this far past the junction
  deadlock_s: 120.0         # [s] two minutes without getting through is a deadlock on any of the suite's streams
  stopped_speed: 0.1        # [m/s]
  stop_zone: 15.0           # [m] stops farther back are queueing, not yielding
  critical_gap: 5.0         # [s] typical critical gap for a minor-road manoeuvre (HCM: 4-7 s)
baselines:
  always_stop_wait: 2.0     # [s] OpenPlanner's stop-line wait
  # comfort_decel: ego's comfortable braking, vehicle.comfort_decel (giveway/runtime/vehicle.yaml)
noise:
  # A profile lists what differs from `none`; the rest is none's.
  none:
    position_sigma: 0.0     # [m]
    heading_sigma: 0.0      # [rad]
    speed_sigma: 0.0        # [m/s]
    miss_probability: 0.0   # [-]
    signal_miss_probability: 0.0   # [-]
    range: null             # [m] null: bridge.fov_range
    latency: 0.0            # [s]
    ghost_rate: 0.0         # [1/s] no ghosts
    ghost_duration: 0.5     # [s] a false track a tracker keeps for a few frames before dropping it
    ghost_max_speed: 15.0   # [m/s] up to 54 km/h: as fast as the scenarios' traffic
  mild:
    position_sigma: 0.3
    heading_sigma: 0.03
    speed_sigma: 0.3
    miss_probability: 0.05
    signal_miss_probability: 0.2   # indicators are read less reliably than boxes
    range: 100.0
    latency: 0.1
  harsh:
    position_sigma: 1.0
    heading_sigma: 0.1
    speed_sigma: 1.0
    miss_probability: 0.2
    signal_miss_probability: 0.5
    range: 60.0
    latency: 0.3
  urban:
    # a busy street: boxes half a metre off, one in ten missed, parked cars and walls
    # cutting the view to 60 m, a slower perception stack, now and then a ghost
    position_sigma: 0.5
    heading_sigma: 0.05
    speed_sigma: 0.5
    miss_probability: 0.1
    signal_miss_probability: 0.3
    range: 60.0
    latency: 0.2
    ghost_rate: 0.2         # one every 5 s of perception
