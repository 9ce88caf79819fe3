import glob

from setuptools import find_packages, setup

package_name = 'flap_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # command-line tools for people (on PATH after sourcing install/setup.bash)
        ('bin', glob.glob('scripts/*')),
        ('share/' + package_name + '/foxglove', ['foxglove/flap_rig.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='flap developers',
    maintainer_email='flap@example.org',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    entry_points={
        # ROS executables: install/flap_analysis/lib/flap_analysis/<name>, found by `ros2 run flap_analysis <name>`
        'console_scripts': [
            'analysis_node = flap_analysis.ros.analysis_node:main',
            'flap_analyze = flap_analysis.cli.analyze:main',
            'flap_qsbe = flap_analysis.cli.qsbe:main',
            'flap_monitor = flap_analysis.ros.monitor_cli:main',
            'foxglove_node = flap_analysis.ros.foxglove_node:main',
        ],
    },
)
