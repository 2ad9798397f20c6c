# The closed loop's settings of the pipeline's services (giveway demo, giveway eval, and
# giveway up when it runs episodes): each
# entry reaches its service as `--set KEY=VALUE`, after the service's own YAML, in this order.
# Loaded and checked by giveway/sim/closed_loop.py.
#
# vehicle: ego's capabilities in the closed loop, given as `--set vehicle.KEY=VALUE` to every
# service that plans with them (giveway/runtime/vehicle.yaml has the defaults). Those defaults
# suit a 30 km/h yield area and no v1 stream carries lane limits to the FSM; the scenarios are
# 50 km/h urban roads up to 130 km/h on-ramps, and the bridge caps ego at each lane's limit
# (the decider's timing takes each lane's limit too), so in the closed loop ego may cruise up to
# the fastest road's limit, with a brisker acceleration (ISO 15622's 2 m/s², below the ego
# vehicle type's 2.6), as SUMO's own driver does; the decider's model of ego's time costs gets
# the same figures.
#
# In the closed loop the EgoState of every step does come, so the decider and the FSM wait
# for it as long as it takes (up to 1 s, not 0.1 s): on an overloaded machine (two
# evaluations side by side) it can be more than 0.1 s behind, and a decision on the step
# before would make the run depend on that.
#
# The closed loop runs in lockstep: simulated time stands still while the bridge waits, so the
# services' wall-clock silence watchdogs (the FSM's decision_timeout and ego_timeout, the
# decider's prediction_timeout) measure the simulator's speed, not the pipeline's health. A
# slow step (a SUMO step on a loaded machine) would make them step the machine with a stale
# input, whose output the bridge never applies (it waits for the answer carrying its step's
# seq) but whose state the next steps inherit: the run would depend on wall-clock speed. They
# are set to lockstep_watchdog, above the bridge's lockstep_timeout (sim.yaml), which brakes
# ego on an unanswered step and counts it stale instead. In real time (`giveway up --clock
# realtime`) time runs on while the bridge waits, so they keep the services' own values.
lockstep_watchdog: 10.0  # [s]
watchdogs:
  fsm: [decision_timeout, ego_timeout]
  decider: [prediction_timeout]
vehicle:
  max_speed: 36.11   # [m/s] 130 km/h; each lane's own limit caps it
  max_accel: 2.0     # [m/s²]
services:
  fsm:
    ego_sync_timeout: 1.0
  decider:
    ego_sync_timeout: 1.0
