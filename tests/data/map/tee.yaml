# A T-junction by hand: the main road runs west -> east (two lanes), a side road
# comes from the south and gives way where it meets the main road.
map_id: tee
lanes:
  - id: main_w
    centerline: [[-60, 0], [0, 0]]
    successors: [main_e, turn_in]
    left: main_w_l
    speed_limit: 13.9
    width: 3.5
  - id: main_w_l
    centerline: [[-60, 3.5], [0, 3.5]]
    successors: [main_e_l]
    right: main_w
  - id: main_e
    centerline: [[0, 0], [20, 0]]
    successors: [main_far]
    left: main_e_l
  - id: main_far
    centerline: [[20, 0], [60, 0]]
  - id: main_e_l
    centerline: [[0, 3.5], [60, 3.5]]
    right: main_e
  - id: side
    centerline: [[10, -50], [10, -6]]
    successors: [turn_out]
    speed_limit: 8.3
  - id: turn_out
    centerline: [[10, -6], [10, -3], [13, 0], [20, 0]]
    successors: [main_far]
    is_junction: true
  - id: turn_in
    centerline: [[0, 0], [7, 0], [10, -3], [10, -6]]
    successors: [side_out]
    is_junction: true
  - id: side_out
    centerline: [[10, -6], [10, -50]]
stop_lines:
  - lane: side
    kind: yield
    source: sign_de205
    right_of_way_lanes: [main_w, main_e, main_far]
  - id: crosswalk_stop
    lane: main_w
    kind: stop
    at: 40.0
