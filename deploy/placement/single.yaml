# Everything on one computer: one router, every service a client of it.
vehicle: ego
zenoh_port: 7447
subnet: 10.77.0.0/24
computers:
  main:
    address: 10.77.0.11
    services: [map, prediction, decider, fsm, bridge]
