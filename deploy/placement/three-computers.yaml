# Three in-vehicle computers: perception side, planning, control (+ the simulator
# standing in for the vehicle). Each runs a router; routers form a full mesh.
vehicle: ego
zenoh_port: 7447
subnet: 10.77.0.0/24
computers:
  sensing:
    address: 10.77.0.11
    services: [map, prediction]
  planning:
    address: 10.77.0.12
    services: [decider]
  control:
    address: 10.77.0.13
    services: [fsm, bridge]
