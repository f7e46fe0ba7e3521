
from setuptools import find_packages, setup

package_name = 'maglev_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['fastdds_discovery.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),

    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='maglev rig maintainers',
    maintainer_email='maintainers@maglev-rig.invalid',
    description='Interface contract of the maglev rig (topic names, message types, QoS, '
                'conversions) and, in maglev_msgs_py.node, the runtime every rig node runs on.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [

        ],
    },
)
