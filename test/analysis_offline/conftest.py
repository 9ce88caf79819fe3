"""Shared fixtures for the offline analyzer tests: a typestore and the truth helpers."""
from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_typestore


@pytest.fixture(scope='session')
def jazzy():
    return get_typestore(Stores.ROS2_JAZZY)
