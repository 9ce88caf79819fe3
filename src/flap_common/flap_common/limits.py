"""The paper's rig limits (Table 1): nothing outside them is ever commanded.

The one definition: the plan validator, the motor and tunnel cores and their nodes' parameter
ranges all import these. test/workspace/test_contract_once.py refuses a second definition.
"""
from __future__ import annotations

MAX_WIND_SPEED_MPS = 6.0        # freestream speed of the tunnel fan [m/s]
MAX_FREQUENCY_HZ = 5.0          # wingbeat frequency [Hz]
MAX_ABS_PITCH_DEG = 16.0        # body pitch either side of zero [deg]
