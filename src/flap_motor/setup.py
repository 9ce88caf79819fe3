import glob

from setuptools import find_packages, setup

package_name = 'flap_motor'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # command-line tools for people (on PATH after sourcing install/setup.bash)
        ('bin', glob.glob('scripts/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='flap developers',
    maintainer_email='flap@example.org',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    entry_points={
        # ROS executables: install/flap_motor/lib/flap_motor/<name>, found by `ros2 run flap_motor <name>`
        'console_scripts': [
            'motor_node = flap_motor.ros.motor_node:main',
            'tunnel_node = flap_motor.ros.tunnel_node:main',
        ],
    },
)
