# Ego turns left from the minor south arm into the main road: it crosses both priority streams.
ego: {edges: [SC, CW], depart_lane: 0, depart_pos: 10}
streams:
  - {edges: [WC, CE], weight: 0.5}
  - {edges: [EC, CW], weight: 0.5}
  - {edges: [EC, CS], weight: 0.05}
densities: [300, 600, 900]
