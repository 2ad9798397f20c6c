# chosen by giveway tune on generated-train (--per-family 5 --episodes 1 --seed 1 --noise mild): trial 11, success 0.967, worst family time through / SUMO's 1.570
# giveway eval --pipeline-params tuned.yaml
decider:
  follow_time_threshold: 1.1523
  follower_deceleration: 1.5331
  lateral_safety: 0.4996
  lead_time_threshold: 1.1048
  longitudinal_safety: 4.937
  time_threshold: 1.2315
fsm:
  stop_line_wait: 2.4676
