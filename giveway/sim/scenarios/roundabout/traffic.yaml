# Ego enters from the south arm and leaves north: it yields to ring traffic at rS.
ego: {edges: [in_S, ring_SE, ring_EN, out_N], depart_lane: 0, depart_pos: 10}
streams:   # priority traffic reaching rS on the ring; weight x density = veh/h
  - {edges: [in_W, ring_WS, ring_SE, out_E], weight: 0.5}
  - {edges: [in_N, ring_NW, ring_WS, out_S], weight: 0.3}
  - {edges: [in_E, ring_EN, ring_NW, ring_WS, ring_SE, out_E], weight: 0.05}
  - {edges: [in_N, ring_NW, ring_WS, ring_SE, out_E], weight: 0.25}
  - {edges: [in_E, ring_EN, out_N], weight: 0.2}
densities: [300, 600, 900]
