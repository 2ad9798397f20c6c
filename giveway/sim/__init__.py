"""Closed loop in SUMO: the bridge process, scenarios, the referee, baseline policies."""
