from glob import glob

from setuptools import find_packages, setup

package_name = 'maglev_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
        ('share/' + package_name + '/sweeps', sorted(glob('sweeps/*.yaml'))),
        ('share/' + package_name + '/layouts', sorted(glob('layouts/*.json'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='maglev rig maintainers',
    maintainer_email='maintainers@maglev-rig.invalid',
    description='Load injector, bag recorder, bring-up, offline simulation and bag analysis '
                'for the maglev rig.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'injector = maglev_tools.entry:injector',
            'container = maglev_tools.entry:container',
            'recorder = maglev_tools.entry:recorder',
            'viewer = maglev_tools.entry:viewer',
            'rig = maglev_tools.cli:rig_main',
            'maglev = maglev_tools.cli:main'
        ],
    },
)
