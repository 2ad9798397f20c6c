# The space `giveway tune` searches (model: giveway/sim/tune.py). Each entry is one service
# parameter with its range; the defaults in the service's own YAML are the first trial.
# Ranges stay inside what each parameter's README calls sensible.
parameters:
  decider:
    time_threshold: {low: 1.0, high: 3.0}          # [s] TTC below which ego yields
    lead_time_threshold: {low: 0.8, high: 2.5}     # [s] ego ahead of an agent by less: yield
    follow_time_threshold: {low: 1.0, high: 3.0}   # [s] ego behind an agent by less: yield
    longitudinal_safety: {low: 2.0, high: 5.0}     # [m]
    lateral_safety: {low: 0.0, high: 0.5}          # [m]
    ego_start_delay: {low: 0.3, high: 1.2}         # [s]
  fsm:
    stop_line_wait: {low: 1.0, high: 3.0}          # [s]
    clear_hold: {low: 0.2, high: 1.0}              # [s]
