"""The interface contract of ../shared/DESIGN.md, transcribed: message -> [(field, type)]."""

CONTRACT = {
    'Wingbeat': [('header', 'std_msgs/Header'), ('index', 'uint64'), ('period_s', 'double')],
    'TunnelState': [('header', 'std_msgs/Header'), ('wind_speed_mps', 'double'),
                    ('air_density_kgpm3', 'double')],
    'TrialSpec': [('trial_id', 'string'), ('body_config', 'string'), ('wings_attached', 'boolean'),
                  ('wind_speed_mps', 'double'), ('frequency_hz', 'double'), ('pitch_rad', 'double'),
                  ('n_wingbeats', 'uint32'), ('duration_s', 'double')],
    'TrialEvent': [('header', 'std_msgs/Header'), ('event', 'uint8'), ('sweep_id', 'string'),
                   ('spec', 'flap_msgs/TrialSpec')],
    'RigDescription': [('chord_m', 'double'), ('span_m', 'double'), ('tip_radius_m', 'double'),
                       ('amplitude_rad', 'double'), ('wing_area_m2', 'double'),
                       ('le_offset_m', 'double'), ('sensor_serial', 'string'),
                       ('sensor_rpy_rad', 'double[3]')],
}
CONSTANTS = {'TrialEvent': {'START': 0, 'END': 1, 'ABORT': 2}}
