# Map service defaults (model: params.py; README.md says why each value). Pass a file with
# the entries you change with --params (merged over these), or override single entries
# with --set key=value (e.g. --set routing.lane_changes=false).

# [m] spacing of the lane waypoints resampled from each centerline. The decider
# measures distances along these points (paper section 4.1), 1 m keeps that error
# below a few centimetres on curves while a 300 m lane stays at 300 points.
waypoint_spacing: 1.0
# [m] lane width where the map has none (SUMO's default is 3.2, roads 3-3.75).
default_lane_width: 3.5
# [m/s] speed limit where the map has none: 50 km/h, the urban default in most countries.
default_speed_limit: 13.89
# [deg] [lat, lon] of the Lanelet2 UTM projector origin; null takes the mean of the
# file's nodes. The Lanelet2 example map uses [49.0, 8.4].
lanelet2_origin: null
# [m] a Lanelet2 node farther than this from the origin means the origin is wrong.
max_origin_distance: 50000.0
routing:
  # [-] routes may change lanes to a neighbour (lanelet2's RoutingGraph does too).
  lane_changes: true
  # [m] cost of one lane change, lanelet2's RoutingCostDistance default.
  lane_change_cost: 10.0
  # [m] and [rad]: limits of the nearest-lane match of a pose (route from poses).
  nearest_lane_max_distance: 3.0
  nearest_lane_max_heading_difference: 0.785   # [rad] 45°
