"""Shared runtime of every service: Zenoh sessions, typed pub/sub, diagnostics, logs."""

from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.runtime.log import Logger
from giveway.runtime.node import Node

__all__ = ["Logger", "Node", "RuntimeConfig", "zenoh_config"]
