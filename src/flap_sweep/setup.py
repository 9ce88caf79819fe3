import glob

from setuptools import find_packages, setup

package_name = 'flap_sweep'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # command-line tools for people (on PATH after sourcing install/setup.bash)
        ('bin', glob.glob('scripts/*')),
        # sweep plans (demo.yaml for make demo, paper.yaml = the paper's protocol)
        ('share/' + package_name + '/plans', glob.glob('plans/*.yaml')),
        # `ros2 launch flap_sweep sim_rig.launch.py` / `lab_rig.launch.py` and the rig parameters
        ('share/' + package_name + '/launch', glob.glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob.glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='flap developers',
    maintainer_email='flap@example.org',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    entry_points={
        # ROS executables: install/flap_sweep/lib/flap_sweep/<name>, found by `ros2 run flap_sweep <name>`
        'console_scripts': [
            'sweep_node = flap_sweep.ros.sweep_node:main',
            'recorder_node = flap_sweep.ros.recorder_node:main',
            'flap_plan = flap_sweep.cli.plan:main',
            'flap_demo = flap_sweep.cli.demo:main',
        ],
    },
)
