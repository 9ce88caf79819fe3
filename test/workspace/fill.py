"""Fill any ROS message with distinct, deterministic, non-default values."""
import array


_SCALARS = {
    'boolean': lambda i: True, 'octet': lambda i: bytes([i % 256]), 'byte': lambda i: bytes([i % 256]),
    'char': lambda i: i % 128, 'float': lambda i: 0.5 + i, 'double': lambda i: 1.25 + i * 1.0e-3 + i,
    'int8': lambda i: -(i % 100), 'uint8': lambda i: i % 250, 'int16': lambda i: -i, 'uint16': lambda i: i,
    'int32': lambda i: -1000 * i, 'uint32': lambda i: 1000 * i + 7, 'int64': lambda i: -(2 ** 40) - i,
    'uint64': lambda i: 2 ** 40 + i, 'string': lambda i: f'value-{i}-µ',
}


def filled(cls, seed: int = 1):
    """An instance of ``cls`` whose every field differs from its default."""
    import importlib
    msg = cls()
    for i, (name, typ) in enumerate(cls.get_fields_and_field_types().items(), start=seed):
        base, _, rest = typ.partition('[')
        if typ.startswith('sequence<'):
            inner = typ[len('sequence<'):-1].split(',')[0]
            values = [_SCALARS[inner](i + k) for k in range(3)]
            current = getattr(msg, name)
            setattr(msg, name, array.array(current.typecode, values) if isinstance(current, array.array) else values)
        elif rest:  # fixed array
            n = int(rest.rstrip(']'))
            setattr(msg, name, [_SCALARS[base](i + k) for k in range(n)])
        elif base in _SCALARS:
            setattr(msg, name, _SCALARS[base](i))
        elif base == 'builtin_interfaces/Time':
            from builtin_interfaces.msg import Time
            setattr(msg, name, Time(sec=1_700_000_000 + i, nanosec=123_456_789))
        else:
            pkg, _, typename = base.partition('/')
            sub = getattr(importlib.import_module(f'{pkg}.msg'), typename)
            setattr(msg, name, filled(sub, seed=i * 10))
    return msg
