from glob import glob

from setuptools import find_packages, setup

package_name = 'maglev_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='maglev rig maintainers',
    maintainer_email='maintainers@maglev-rig.invalid',
    description='Zero-power controller design, state observer and controller nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'observer = maglev_controller.entry:observer',
            'controller = maglev_controller.entry:controller'
        ],
    },
)
