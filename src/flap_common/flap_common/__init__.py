"""Shared pieces of the flap nodes. Everything outside ``flap_common.ros`` is pure Python."""
