"""Jet-HR2 interface contract: names, topics, QoS, frames and message conversions."""
