from setuptools import find_packages, setup

package_name = 'flap_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='flap developers',
    maintainer_email='flap@example.org',
    description='rosbag2 I/O for flap: contract typestore, segmented writer, recovery, fast reader.',
    license='Apache-2.0',
)
