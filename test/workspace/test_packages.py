"""Every package is a well-formed ROS 2 package whose code only uses what it declares,
and whose pure-Python core imports without rclpy."""
import ast
import subprocess
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))
PY_PACKAGES = [p for p in PACKAGES if (SRC / p / 'setup.py').exists()]

# Python import name -> the rosdep key a package.xml must declare for it.
ROSDEP = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
          'matplotlib': 'python3-matplotlib', 'pymodbus': 'python3-pymodbus'}
ROS_PACKAGES = {'rclpy', 'geometry_msgs', 'std_msgs', 'std_srvs', 'diagnostic_msgs', 'builtin_interfaces',
                'rcl_interfaces', 'action_msgs', 'sensor_msgs', 'rosidl_runtime_py', 'launch',
                'launch_ros', 'ament_index_python', 'lifecycle_msgs', 'tf2_msgs'}
# Python import name -> its PyPI name, for what no distribution packages (no rosdep key):
# named in the package.xml, pinned in requirements.txt and marked there "ros-install", which
# is what tools/setup.sh installs beside a ROS 2 install. pymodbus has a key, but the
# distributions' is older than the 3.10 the drive backends need, so it is installed too.
PIP_ONLY = {'rosbags': 'rosbags', 'foxglove': 'foxglove-sdk', 'nidaqmx': 'nidaqmx',
            'dask': 'dask', 'distributed': 'distributed', 'pymodbus': 'pymodbus'}
VERSION_GTE = {'python3-pymodbus': '3.10'}

# What each package may import from the others: flap_common and flap_bag are the ground floor,
# the device packages stand on it, the analysis above them, the sweep (and its demo) on top.
ALLOWED_FLAP_IMPORTS = {
    'flap_common': {'flap_msgs'},
    'flap_bag': {'flap_common', 'flap_msgs'},
    'flap_daq': {'flap_common', 'flap_msgs'},
    'flap_motor': {'flap_common', 'flap_msgs'},
    'flap_analysis': {'flap_common', 'flap_bag', 'flap_msgs'},
    'flap_sweep': {'flap_common', 'flap_bag', 'flap_analysis', 'flap_msgs'},
}


def test_expected_packages_exist():
    for name in ('flap_msgs', 'flap_common', 'flap_bag', 'flap_daq', 'flap_motor', 'flap_analysis',
                 'flap_sweep'):
        assert name in PACKAGES
    assert set(PY_PACKAGES) <= set(ALLOWED_FLAP_IMPORTS), 'a new package needs its place in the layering'


@pytest.mark.parametrize('name', PACKAGES)
def test_package_xml_is_format_3_and_named_after_its_folder(name):
    pkg = parse_package(str(SRC / name))
    assert pkg.package_format == 3
    assert pkg.name == name
    pkg.validate()
    build_type = pkg.get_build_type()
    assert build_type == ('ament_cmake' if name == 'flap_msgs' else 'ament_python')


@pytest.mark.parametrize('name', PY_PACKAGES)
def test_ament_python_layout(name):
    root = SRC / name
    assert (root / 'resource' / name).is_file(), 'ament index marker resource/<pkg> missing'
    cfg = (root / 'setup.cfg').read_text()
    assert f'install_scripts=$base/lib/{name}' in cfg, 'setup.cfg must install scripts to lib/<pkg> for ros2 run'
    assert (root / name / '__init__.py').is_file()


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


def _package_sources(name: str) -> list[Path]:
    """Every Python file of a package: its module, launch files and scripts."""
    root = SRC / name
    files = [p for p in root.rglob('*.py') if 'build' not in p.parts]
    files += [p for p in (root / 'scripts').glob('*') if p.is_file()] if (root / 'scripts').is_dir() else []
    return files


@pytest.mark.parametrize('name', PY_PACKAGES)
def test_every_import_is_declared(name):
    """A ROS or system import has its exec_depend (a rosdep key where one exists, with the
    version a backend needs); a PyPI-only one is named in package.xml and installed by make
    setup on a ROS install; an import the test does not know fails until it is placed."""
    pkg = parse_package(str(SRC / name))
    deps = pkg.exec_depends + pkg.build_export_depends + pkg.build_depends
    declared = {d.name for d in deps}
    xml = (SRC / name / 'package.xml').read_text()
    ros_install = _ros_install_pins()
    missing, unknown, pip = {}, {}, {}
    for path in _package_sources(name):
        rel = str(path.relative_to(SRC))
        for mod in _imports(path):
            if mod in sys.stdlib_module_names or mod == name or mod == 'setuptools':
                continue
            key = ROSDEP.get(mod) or (mod if (mod in ROS_PACKAGES or mod.startswith('flap_')) else None)
            if key and key not in declared:
                missing.setdefault(key, []).append(rel)
            if mod in PIP_ONLY and (PIP_ONLY[mod] not in xml or PIP_ONLY[mod] not in ros_install):
                pip.setdefault(PIP_ONLY[mod], []).append(rel)
            if not key and mod not in PIP_ONLY:
                unknown.setdefault(mod, []).append(rel)
    assert not missing, f'{name}/package.xml does not declare {missing}'
    assert not pip, (f'{name}: PyPI-only imports {pip} must be named in its package.xml and '
                     'pinned in requirements.txt with a "# ros-install" mark')
    assert not unknown, (f'{name} imports {unknown}: give each a rosdep key (ROSDEP), a ROS '
                         'package (ROS_PACKAGES) or a PyPI pin (PIP_ONLY) in this test, and declare it')
    for d in deps:
        if d.name in VERSION_GTE:
            assert d.version_gte == VERSION_GTE[d.name], \
                f'{name}/package.xml: {d.name} needs version_gte="{VERSION_GTE[d.name]}"'


def _ros_install_pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        if '==' in line and '# ros-install' in line:
            pkg, ver = line.split('#')[0].strip().split('==')
            pins[pkg] = ver
    return pins


def test_the_declaration_check_sees_an_undeclared_launch_import(tmp_path):
    """The check reads launch files, not only the module (launch_ros was missed before)."""
    launch = tmp_path / 'demo.launch.py'
    launch.write_text('from launch_ros.actions import Node\nimport launch\n')
    assert _imports(launch) == {'launch_ros', 'launch'}


def _core_modules(name: str) -> list[str]:
    base = SRC / name
    mods = []
    for path in (base / name).rglob('*.py'):
        rel = path.relative_to(base).with_suffix('')
        parts = list(rel.parts)
        if 'ros' in parts:
            continue
        if parts[-1] == '__init__':
            parts = parts[:-1]
        mods.append('.'.join(parts))
    return sorted(mods)


@pytest.mark.parametrize('name', PY_PACKAGES)
def test_package_imports_only_from_packages_below_it(name):
    wrong = {}
    for path in (SRC / name / name).rglob('*.py'):
        for mod in _imports(path):
            if mod.startswith('flap_') and mod != name and mod not in ALLOWED_FLAP_IMPORTS[name]:
                wrong.setdefault(mod, []).append(str(path.relative_to(SRC)))
    assert not wrong, f'{name} imports packages at or above its own level: {wrong}'


@pytest.mark.parametrize('name', PY_PACKAGES)
def test_only_ros_subpackage_imports_rclpy_anywhere_in_the_source(name):
    """Read the source (AST, every import statement, lazy ones inside functions included)."""
    offenders = []
    for path in (SRC / name / name).rglob('*.py'):
        rel = path.relative_to(SRC / name / name)
        if rel.parts[0] == 'ros':
            continue
        if 'rclpy' in _imports(path):
            offenders.append(str(path.relative_to(SRC)))
    assert not offenders, f'rclpy imported outside {name}/ros/: {offenders}'


def test_rclpy_guard_sees_a_lazy_import(tmp_path):
    probe = tmp_path / 'lazy.py'
    probe.write_text('def f():\n    import rclpy.node\n    from rclpy.executors import X\n')
    assert 'rclpy' in _imports(probe)


@pytest.mark.parametrize('name', PY_PACKAGES)
def test_rosbags_users_say_so_and_the_pin_exists(name):
    """rosbags has no rosdep key: a package that imports it names it in package.xml (the
    comment pointing at requirements.txt) and requirements.txt pins it."""
    users = [p for p in (SRC / name / name).rglob('*.py') if 'rosbags' in _imports(p)]
    if not users:
        return
    assert 'rosbags' in (SRC / name / 'package.xml').read_text(), \
        f'{name} imports rosbags ({users[0].name}) but its package.xml does not mention it'
    pins = [line for line in (ROOT / 'requirements.txt').read_text().splitlines()
            if line.startswith('rosbags==')]
    assert pins, 'requirements.txt must pin rosbags'


@pytest.mark.parametrize('name', PY_PACKAGES)
def test_core_imports_without_rclpy(name):
    """Everything outside <pkg>/ros/ must import with rclpy made unimportable."""
    mods = _core_modules(name)
    code = (
        'import sys\n'
        'class Block:\n'
        '    def find_spec(self, fullname, path=None, target=None):\n'
        '        if fullname == "rclpy" or fullname.startswith("rclpy."):\n'
        '            raise ImportError("rclpy is blocked: core modules must not import it")\n'
        'sys.meta_path.insert(0, Block())\n'
        f'sys.path.insert(0, {str(SRC / name)!r})\n'
        f'sys.path.insert(0, {str(SRC / "flap_common")!r})\n'
        f'sys.path.insert(0, {str(SRC / "flap_bag")!r})\n'
        'import importlib\n'
        f'for m in {mods!r}:\n'
        '    importlib.import_module(m)\n'
        'print("ok", len(sys.modules))\n')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
