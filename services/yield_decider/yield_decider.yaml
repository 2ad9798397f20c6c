# Yield decider defaults. Units in brackets; services/yield_decider/README.md says why each value.
# Ego's capabilities (ego_max_speed, ego_acceleration, comfort_deceleration, emergency_deceleration)
# come from giveway/runtime/vehicle.yaml; --set vehicle.KEY=VALUE or --set NAME=VALUE overrides them.
planning_horizon: 200.0            # [m]
yield_kinds: [yield, stop, all_way_stop]
conflict_zone_length: 30.0         # [m]
rear_distance: 30.0                # [m]
route_spacing: 1.0                 # [m]
path_spacing: 2.0                  # [m]
agent_range: 300.0                 # [m]
max_path_length: 400.0             # [m]
max_agent_speed: 70.0              # [m/s]
max_route_offset: 20.0             # [m]
lane_assignment_threshold: 3.0     # [m]
max_yaw_deviation: 0.2617993877991494 # [rad] 15°
follower_lane_check: true
intersect_distance: 1.5            # [m]
stop_line_tolerance: 0.5           # [m]
time_threshold: 2.0                # [s]
lead_time_threshold: 1.5           # [s]
follow_time_threshold: 1.75        # [s]
follow_lead_time_threshold: 1.75   # [s]
follower_deceleration: 2.0        # [m/s²]
follow_heading: 0.7853981633974483 # [rad] 45°
lateral_safety: 0.15               # [m]
longitudinal_safety: 3.5           # [m]
ego_start_delay: 0.6               # [s] = fsm clear_hold + one cycle
perception_latency: 0.0            # [s] your perception's latency (the closed loop: the noise profile's)
slow_agent_threshold: 5.0          # [m/s]
slow_agent_speed: 5.0              # [m/s]
slow_agent_acceleration: 1.5       # [m/s²]
slow_agent_stop_line_distance: 8.0 # [m]
blocked_distance: 12.0             # [m]
blocked_lateral_margin: 0.5        # [m]
min_mode_probability: 0.02
stop_mode_speed: 3.0               # [m/s]
reprediction_horizon: 8.0          # [s]
reprediction_step: 0.5             # [s]
hold_enabled: true
clear_hold_time: 0.5               # [s]
pass_judge_enabled: true
pass_judge_delay: 0.5              # [s]
emergency_ttc: 1.0                 # [s]
committed_min_speed: 0.5           # [m/s]
all_way_stop_radius: 30.0          # [m]
arrival_distance: 3.0              # [m]
standing_past_line: 2.0            # [m]
arrival_speed: 1.0                 # [m/s]
arrival_tie: 1.0                   # [s]
turn_wait_limit: 8.0               # [s]
stop_expected_deceleration: 3.0    # [m/s²]
own_line_give_way: true
perception_range: null             # [m] null: the edge of perception is not checked
edge_speed_factor: 1.1             # [-]
right_of_way_check: true
list_filtered_agents: false        # true: every agent in the decision, not only the vehicles of interest
max_ego_age: 0.5                   # [s]
ego_sync_timeout: 0.1              # [s]
restart_gap: 5.0                   # [s]
prediction_timeout: 0.5            # [s]
failsafe_period: 0.5               # [s]
