"""Behaviour state machine: OpenPlanner's states (paper Fig. 2) plus YieldStop / YieldWait."""
