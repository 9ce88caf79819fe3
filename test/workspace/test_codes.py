"""flap_common.codes mirrors the flap_msgs constants exactly (every one of them, both ways)."""
import pytest

from flap_common.codes import TrialEventCode, WingMode


def _constants(cls) -> dict[str, int]:
    return {k: v for k, v in vars(cls).items() if k.isupper() and isinstance(v, int)
            and not k.startswith('_')}


@pytest.mark.parametrize('enum, msg_name', [(TrialEventCode, 'TrialEvent'), (WingMode, 'WingState')])
def test_codes_equal_the_message_constants(enum, msg_name):
    import flap_msgs.msg
    msg_cls = getattr(flap_msgs.msg, msg_name)
    assert _constants(msg_cls) == {e.name: e.value for e in enum}


def test_diagnostic_levels_equal_the_message_constants():
    from diagnostic_msgs.msg import DiagnosticStatus
    from flap_common.codes import DiagnosticLevel
    for level in DiagnosticLevel:
        assert getattr(DiagnosticStatus, level.name) == bytes([level.value])
