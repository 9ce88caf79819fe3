from setuptools import find_packages, setup

package_name = 'flap_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # the rig's URDF at the default (identity) mounting; nodes publish it from the rig's
        # configuration on /robot_description (flap_common.rig_model)
        ('share/' + package_name + '/urdf', ['urdf/flap_rig.urdf']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='flap developers',
    maintainer_email='flap@example.org',
    description='Shared pieces of the flap nodes.',
    license='Apache-2.0',
)
