# The space `giveway tune` searches (model: giveway/sim/tune.py). Each entry is one service
# parameter with its range; the defaults in the service's own YAML are the first trial.
# The decider's gap acceptance (its time windows and safety box) and the FSM's stop at a
# stop sign; ranges stay inside what each parameter's README calls sensible, and above the
# decider's emergency_ttc (1 s), which every time window must not undercut.
parameters:
  decider:
    time_threshold: {low: 1.0, high: 3.0}          # [s] crossing: agent after ego by less: collision
    lead_time_threshold: {low: 1.0, high: 2.5}     # [s] crossing: agent before ego by less: collision
    follow_time_threshold: {low: 1.0, high: 3.0}   # [s] merging behind ego: by less: collision
    follow_lead_time_threshold: {low: 1.0, high: 3.0}  # [s] merging ahead of ego: by less: collision
    follower_deceleration: {low: 1.5, high: 3.5}   # [m/s²] what a car coming up behind ego may brake
    longitudinal_safety: {low: 2.0, high: 5.0}     # [m] the safety box ahead and behind
    lateral_safety: {low: 0.0, high: 0.5}          # [m] the safety box to the sides
  fsm:
    stop_line_wait: {low: 1.0, high: 3.0}          # [s] the standstill at a stop sign
