# Ego turns left from its own left-turn lane across oncoming traffic on the main road.
ego: {edges: [WC, CN], depart_lane: 1, depart_pos: 10}
streams:
  - {edges: [EC, CW], weight: 0.9}
  - {edges: [EC, CS], weight: 0.1}
  - {edges: [WC, CE], weight: 0.3}
densities: [300, 600, 900]
