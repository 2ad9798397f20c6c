# Ego crosses the main road straight from the minor south arm.
ego: {edges: [SC, CN], depart_lane: 0, depart_pos: 10}
streams:
  - {edges: [WC, CE], weight: 0.5}
  - {edges: [EC, CW], weight: 0.5}
  - {edges: [WC, CN], weight: 0.05}
  - {edges: [NC, CS], weight: 0.05}
densities: [300, 600, 900]
