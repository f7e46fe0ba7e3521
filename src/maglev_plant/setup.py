from glob import glob

from setuptools import find_packages, setup

package_name = 'maglev_plant'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/scenarios', sorted(glob('scenarios/*.yaml'))),
        ('share/' + package_name + '/tracks', sorted(glob('tracks/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='maglev rig maintainers',
    maintainer_email='maintainers@maglev-rig.invalid',
    description='Nonlinear plant model, rig parameters, load scenarios, the plant simulator '
                'node and the hardware driver of the maglev rig.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant_sim = maglev_plant.entry:plant_sim',
            'hardware_driver = maglev_plant.entry:hardware_driver',
            'board_emulator = maglev_plant.emulator:main'
        ],
    },
)
