# Ego merges from the on-ramp into the right lane of a 80 km/h road without an acceleration lane.
ego: {edges: [RM, MB], depart_lane: 0, depart_pos: 10}
streams:
  - {edges: [AM, MB], weight: 1.0, lane: 0}
  - {edges: [AM, MB], weight: 0.5, lane: 1}
densities: [300, 600, 900]
