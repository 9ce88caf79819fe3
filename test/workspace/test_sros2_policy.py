"""config/sros2/flap_policy.xml, the graph's SROS2 permissions, against the contract's names
(flap_common.topics) and against what each node's source creates: every node may do what it
does and nothing more, and the rules that keep a stranger's node from steering the rig hold
(issue 24). SROS2 itself needs a full ROS install; this checks the policy, not DDS."""
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from flap_common import topics as T

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / 'config' / 'sros2' / 'flap_policy.xml'
SRC = ROOT / 'src'
NODES = {
    'daq_node': SRC / 'flap_daq/flap_daq/ros/daq_node.py',
    'motor_node': SRC / 'flap_motor/flap_motor/ros/motor_node.py',
    'tunnel_node': SRC / 'flap_motor/flap_motor/ros/tunnel_node.py',
    'sweep_node': SRC / 'flap_sweep/flap_sweep/ros/sweep_node.py',
    'recorder_node': SRC / 'flap_sweep/flap_sweep/ros/recorder_node.py',
    'analysis_node': SRC / 'flap_analysis/flap_analysis/ros/analysis_node.py',
    'foxglove_node': SRC / 'flap_analysis/flap_analysis/ros/foxglove_node.py',
    'monitor': SRC / 'flap_analysis/flap_analysis/ros/monitor_node.py',
    'sweep_client': SRC / 'flap_sweep/flap_sweep/ros/sweep_client.py',
}
COMMON = {'publish': {'rosout', 'parameter_events'}, 'subscribe': {'parameter_events'},
          'reply': {'~/describe_parameters', '~/get_parameter_types', '~/get_parameters',
                    '~/get_type_description', '~/list_parameters', '~/set_parameters',
                    '~/set_parameters_atomically'}}
LIFECYCLE = {'publish': '~/transition_event',
             'reply': {'~/change_state', '~/get_state', '~/get_available_states',
                       '~/get_available_transitions', '~/get_transition_graph'}}
KINDS = {('topics', 'publish'): 'publish', ('topics', 'subscribe'): 'subscribe',
         ('services', 'reply'): 'reply', ('services', 'request'): 'request',
         ('actions', 'execute'): 'execute', ('actions', 'call'): 'call'}


def policy() -> dict[str, dict[str, set[str]]]:
    out = {}
    for enclave in ET.parse(POLICY).getroot().iter('enclave'):
        profile = enclave.find('profiles/profile')
        assert enclave.get('path') == f'/flap/{profile.get("node")}' and profile.get('ns') == '/'
        rules = {kind: set() for kind in KINDS.values()}
        for group in profile:
            for (tag, attr), kind in KINDS.items():
                if group.tag == tag and group.get(attr) == 'ALLOW':
                    rules[kind] |= {e.text for e in group}
        out[profile.get('node')] = rules
    return out


def _constants(text: str) -> dict[str, str]:
    """Module-level NAME = topics.X / 'literal' of a node's source."""
    out = {}
    for name, value in re.findall(r"^([A-Z_]+) = (topics\.[A-Z_]+|T\.[A-Z_]+|'[^']*')", text, re.M):
        out[name] = getattr(T, value.split('.')[1]) if '.' in value and not value.startswith("'") else value.strip("'")
    return out


def _name(expr: str, consts: dict[str, str]) -> str:
    m = re.fullmatch(r'(?:topics|T)\.relative\((?:(?:topics|T)\.)?([A-Z_]+)\)|(?:topics|T)\.([A-Z_]+)|([A-Z_]+)', expr)
    assert m, expr
    key = next(g for g in m.groups() if g)
    value = getattr(T, key, None) or consts[key]
    return value.lstrip('/')


def used(node: str) -> dict[str, set[str]]:
    """What the node's source creates (names relative, as in the policy)."""
    text = NODES[node].read_text()
    consts = _constants(text)
    arg = r'((?:topics|T)\.relative\((?:(?:topics|T)\.)?[A-Z_]+\)|(?:topics|T)\.[A-Z_]+)'
    found = {kind: set() for kind in KINDS.values()}
    for kind, pattern in (('publish', rf'create_publisher\(\s*\w+,\s*{arg}'),
                          ('subscribe', rf'(?:create_subscription|inbox\.subscribe)\(\s*\w+,\s*{arg}'),
                          ('reply', rf'create_service\(\s*\w+,\s*{arg}'),
                          ('request', rf'create_client\(\s*\w+,\s*{arg}'),
                          ('execute', rf'ActionServer\(self, \w+, {arg}'),
                          ('call', rf'ActionClient\(node, \w+, {arg}')):
        found[kind] |= {_name(e, consts) for e in re.findall(pattern, text)}
    if 'DiagnosticsPublisher(' in text or 'Inbox(' in text:
        found['publish'].add(T.DIAGNOSTICS.lstrip('/'))
    if 'RigModelPublisher(' in text:     # flap_common.ros.rig_model
        found['publish'] |= {n.lstrip('/') for n in (T.ROBOT_DESCRIPTION, T.JOINT_STATES, T.TF_STATIC, T.TF)}
    if 'LeaseGuard(' in text:
        found['subscribe'].add(T.MOTOR_HEARTBEAT.lstrip('/'))
    if "create_service(Trigger, '~/tare'" in text:
        found['reply'].add('~/tare')
    if re.search(r'class \w+\((\w+, )*LifecycleNode\):', text):   # a managed node: rclpy.lifecycle's services and topic
        found['publish'].add(LIFECYCLE['publish'])
        found['reply'] |= LIFECYCLE['reply']
    return found


def dynamic(node: str) -> dict[str, set[str]]:
    """What a node creates from a table rather than a literal name."""
    if node == 'recorder_node':
        from flap_sweep.recorded_topics import KNOWN_TOPICS
        return {'subscribe': {n.lstrip('/') for n in KNOWN_TOPICS}}
    if node == 'foxglove_node':
        from flap_analysis.foxglove.channels import FORWARDED, FULL_RATE
        return {'subscribe': {s.topic.lstrip('/') for s in (*FORWARDED, FULL_RATE)}}
    if node == 'monitor':
        text = NODES[node].read_text()
        return {'subscribe': {getattr(T, k).lstrip('/') for k in re.findall(r'\(\w+, topics\.([A-Z_]+), state\.', text)}}
    if node == 'sweep_node':
        text = NODES[node].read_text()
        heartbeats = re.search(r'^HEARTBEAT_TOPICS = \(([^)]*)\)', text, re.M).group(1)
        # the DAQ's tare and its sim parameters, by the daq_node name (parameter daq_node)
        return {'publish': {getattr(T, k).lstrip('/') for k in re.findall(r'topics\.([A-Z_]+)', heartbeats)},
                'request': {'daq_node/tare', 'daq_node/set_parameters'}}
    if node == 'sweep_client':
        return {'request': {'sweep_node/get_parameters'}}
    return {}


def test_every_node_may_do_what_its_source_does_and_nothing_more():
    rules = policy()
    assert set(NODES) <= set(rules)
    for node in NODES:
        need = used(node)
        for kind, names in dynamic(node).items():
            need[kind] |= names
        for kind in KINDS.values():
            allowed = rules[node][kind] - COMMON.get(kind, set())
            assert need[kind] <= allowed | COMMON.get(kind, set()), \
                f'{node} {kind}s {sorted(need[kind] - allowed)} but the policy does not allow it'
            assert allowed <= need[kind], f'{node} may {kind} {sorted(allowed - need[kind])}, which it never does'


def test_only_the_sweep_steers_the_rig_and_only_the_recorder_confirms():
    rules = policy()

    def who(kind, name):
        return {node for node, r in rules.items() if name.lstrip('/') in r[kind]}
    assert who('publish', T.MOTOR_HEARTBEAT) == {'sweep_node'}
    assert who('publish', T.RECORDER_TRIALS) == {'recorder_node'}
    assert who('publish', T.SWEEP_EVENTS) == {'sweep_node'}
    for service in (T.TUNNEL_SET_WIND, T.MOTOR_SET_PITCH, T.MOTOR_SET_WINGBEAT):
        assert who('request', service) == {'sweep_node'}, service
    assert who('call', T.SWEEP_RUN) == {'sweep_client'} and who('execute', T.SWEEP_RUN) == {'sweep_node'}
    assert who('publish', T.FT_WRENCH) == {'daq_node'}


def test_every_name_is_a_contract_name_and_every_contract_topic_has_one_publisher():
    rules = policy()
    contract = {v.lstrip('/') for k, v in vars(T).items() if k.isupper() and isinstance(v, str) and v.startswith('/')}
    extra = {'motor/confirm_pitch', '~/tare', 'daq_node/tare', 'daq_node/set_parameters',
             'sweep_node/get_parameters', LIFECYCLE['publish']} | LIFECYCLE['reply'] | set().union(*COMMON.values())
    for node, r in rules.items():
        for kind, names in r.items():
            assert names <= contract | extra, f'{node} {kind}: {sorted(names - contract - extra)} not in the contract'
    published = [n for r in rules.values() for n in r['publish'] - COMMON['publish']]
    topic_names = set(published) | {n for r in rules.values() for n in r['subscribe'] - COMMON['subscribe']}
    private = {n for n in topic_names if n.startswith('~/')}     # one per node (transition_event)
    for name in topic_names - {T.DIAGNOSTICS.lstrip('/')} - private:
        # q comes from the DAQ's pitot input or from the lab's own transducer node: one runs
        n = 2 if name == T.TUNNEL_DYNAMIC_PRESSURE.lstrip('/') else 1
        assert published.count(name) == n, f'{name}: {published.count(name)} publishers in the policy'
