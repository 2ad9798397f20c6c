# Ego turns around through the median opening from its own left lane and merges into the westbound
# carriageway, giving way to westbound traffic at the median's end (junction CW).
ego: {edges: [EB_in, median, WB_out], depart_lane: 1, depart_pos: 10}
streams:
  - {edges: [WB_in, WB_out], weight: 1.0}
  - {edges: [EB_in, EB_out], weight: 0.3, lane: 0}
densities: [300, 600, 900]
