"""hardware_id of the motor's controller for /diagnostics: its serial and address."""
from __future__ import annotations

from flap_motor.backends.galil_client import GalilError


def galil_hardware_id(client) -> str:
    """'galil-<serial>@<host>:<port>', the serial from ``MG _BN`` (the processor board's serial,
    command reference: BN); 'galil@<host>:<port>' when the controller does not answer it."""
    address = f'{client.host}:{client.port}'
    try:
        serial = client.query_float('MG _BN')
    except (GalilError, OSError, ValueError):   # a refusal: the address still names the device
        return f'galil@{address}'
    return f'galil-{int(serial)}@{address}'
